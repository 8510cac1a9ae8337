"""``transpec3d calibrate``: calibrate the rig from a capture directory and write rig.yaml."""

from __future__ import annotations

import click

from transpec3d.cli._options import out_option
from transpec3d.cli._output import emit, summary_options
from transpec3d.cli._progress import progress_reporter



@click.command("calibrate")
@click.argument("capture", type=click.Path(file_okay=False))
@out_option(type=click.Path(dir_okay=False),
              help="Rig file to write [CAPTURE/rig.yaml].")
@click.option("--bootstrap", "bootstrap", type=int, default=None, metavar="N",
              help="Bootstrap replicates of the calibration stored in rig.yaml's uncertainty "
                   "section; 0 = none [32].")
@summary_options
def calibrate_command(capture, out, bootstrap, json_mode, quiet):
    """Calibrate sensor2, the turning axis, Δα and the wcs from CAPTURE's calibration/ scans.

    \b
    Example: transpec3d calibrate capture -o capture/rig.yaml
    """
    from pathlib import Path

    from transpec3d.pipeline._pool import start_default_pool

    start_default_pool("transpec3d.pipeline.calibrate")  # it imports while this process does
    from rich import box
    from rich.table import Table

    from transpec3d.pipeline.calibrate import CalibrateParams, calibrate_capture

    params = CalibrateParams() if bootstrap is None else CalibrateParams(bootstrap=bootstrap)
    out = Path(capture) / "rig.yaml" if out is None else Path(out)
    with progress_reporter(enabled=not quiet) as progress:
        result = calibrate_capture(capture, out=out, progress=progress, params=params)
    lines = []
    for report in result.tables:
        table = Table(title=report.title, box=box.SIMPLE_HEAD, padding=(0, 1))
        for index, column in enumerate(report.columns):
            table.add_column(column, justify="left" if index == 0 else "right")
        for row in report.rows:
            table.add_row(*(str(cell) for cell in row))
        lines.append(table)
    lines.append(f"rig written to {out}")
    rig = result.rig
    summary = {"rig_file": out, "delta_alpha_deg": rig.delta_alpha_deg,
               "specimen_angle_deg": rig.specimen_angle_deg,
               "axis": {"point_mm": rig.axis.point, "direction": rig.axis.direction},
               "sensor2": {"focal_px": rig.sensor2.focal, "baseline_mm": rig.sensor2.baseline},
               "tables": [{"title": report.title, "columns": report.columns,
                           "rows": [[str(cell) for cell in row] for row in report.rows]}
                          for report in result.tables]}
    emit(summary, lines, json_mode=json_mode, quiet=quiet, width=120)
