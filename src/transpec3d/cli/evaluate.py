"""``transpec3d evaluate``: score a stereo method on a data set, or one prediction file."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator

import click

from transpec3d.cli._options import DomainChoice, build, naming_options, out_option, \
    placement_lines, scheduler_option
from transpec3d.cli._output import emit, summary_options, warn
from transpec3d.cli._progress import progress_reporter
from transpec3d.errors import TranspecError

_PAIR_USAGE = "score a pair with both --gt and --pred, and no DATASET, --method or --predictions"
_TABLE_METRICS = (("density", "dens %"), ("mae", "EPE"), ("rmse", "RMSE"), ("bad_1", "bad-1"),
                  ("bad_2", "bad-2"), ("bad_3", "bad-3"), ("d1", "D1"), ("a95", "A95"))


@click.command("evaluate")
@click.argument("dataset", required=False, type=click.Path(file_okay=False))
@click.option("--method", type=DomainChoice("transpec3d.stereo.matching", "METHODS"),
              help="Built-in baseline (OpenCV).")
@click.option("--predictions", type=click.Path(),
              help="Folder scenes/<id>/disp0_<kk>.{pfm,npy,png}.")
@click.option("--split", help="Only the scenes of this split.")
@click.option("--resolution", type=DomainChoice("transpec3d.dataset.results", "RESOLUTIONS"),
              default="full", show_default=True,
              help="Score at this resolution: ground truth and predictions downsampled by 1, "
                   "2 or 4.")
@click.option("--missing", type=DomainChoice("transpec3d.metrics.disparity", "MISSING_POLICIES"),
              default="bad", show_default=True,
              help="Missing predictions: bad (Middlebury), fill (KITTI background "
                   "interpolation), ignore.")
@out_option(type=click.Path(),
              help="Results folder [DATASET/evaluation/<method>_<resolution>, where report looks].")
@click.option("--png-scale", type=float,
              help="Value scale of grey+alpha PNG predictions without a scale chunk.")
@click.option("--protocol", type=DomainChoice("transpec3d.metrics.protocols", "PROTOCOLS"),
              default="transpec3d", show_default=True,
              help="Whose conventions and metric names: ours, or a benchmark's official figures.")
@click.option("--gt-invalid", type=float,
              help="Value marking invalid pixels of a --gt file (needed for .npy).")
@click.option("--ndisp", type=float,
              help="Middlebury protocol: disparity bound [calib.txt beside --gt].")
@click.option("--max-gt-uncertainty", type=float, metavar="U",
              help="Score only pixels whose ground truth is good to U px (disp0GT_unc.pfm, "
                   "at the evaluated resolution) [all pixels].")
@click.option("--gt", "gt_path", type=click.Path(), help="Score one pair: ground-truth file ...")
@click.option("--pred", "pred_path", type=click.Path(), help="... and prediction file.")
@scheduler_option
@summary_options
def evaluate_command(dataset, method, predictions, split, resolution, missing, out, png_scale,
                     protocol, gt_invalid, ndisp, max_gt_uncertainty, gt_path, pred_path,
                     scheduler, json_mode, quiet):
    """Score a method on DATASET (tables printed, JSON and CSV written), or one --gt/--pred pair.

    \b
    Example: transpec3d evaluate dataset --method sgbm --resolution half
    Example: transpec3d evaluate --gt disp0GT.pfm --pred disp0_00.pfm --json
    Example: transpec3d evaluate --gt disp_00.npy --pred pred.npy --protocol booster
    Example: transpec3d evaluate dataset --method sgbm --max-gt-uncertainty 0.05
    """
    if (gt_path or pred_path or protocol != "transpec3d") and _scheduler_asked_for(scheduler):
        raise TranspecError("--scheduler: only the scenes of a DATASET scored with --protocol "
                            "transpec3d run on a cluster, not a --gt/--pred pair or another "
                            "protocol")
    if (gt_path or pred_path) and max_gt_uncertainty is not None:
        raise TranspecError("--max-gt-uncertainty scores a DATASET (its scenes' "
                            "disp0GT_unc.pfm), not a --gt/--pred pair")
    if protocol != "transpec3d":
        _evaluate_protocol(dataset, method, predictions, split, resolution, out, png_scale,
                           protocol, gt_invalid, ndisp, max_gt_uncertainty, gt_path, pred_path,
                           json_mode, quiet)
        return
    if gt_path or pred_path:
        if not (gt_path and pred_path) or dataset or method or predictions:
            raise TranspecError(_PAIR_USAGE)
        from transpec3d.pipeline.evaluate import evaluate_pair

        result = evaluate_pair(gt_path, pred_path, missing=missing, png_scale=png_scale,
                               gt_invalid=gt_invalid)
        # evaluate_pair writes inf as the string "inf" (results.json's convention); the
        # printed JSON has null for every number without a finite value.
        summary = dict(result, metrics={name: None if value == "inf" else value
                                        for name, value in result["metrics"].items()})
        emit(summary, _pair_lines(result), json_mode=json_mode, quiet=quiet)
        return
    if dataset is None:
        raise TranspecError("give a DATASET with --method or --predictions, or --gt and --pred")
    from transpec3d.dataset.results import material_contrast, summary_rows
    from transpec3d.pipeline.evaluate import EvaluateParams, evaluate_dataset

    params = build(EvaluateParams, method=method, predictions=predictions, split=split,
                   resolution=resolution, missing=missing, png_scale=png_scale,
                   max_gt_uncertainty=max_gt_uncertainty)
    with progress_reporter(enabled=not quiet) as progress:
        results = evaluate_dataset(dataset, params, out=out, progress=progress,
                                   scheduler=scheduler)
    rows = summary_rows(results)
    contrast = material_contrast(results)
    summary = {key: results[key] for key in ("dataset", "method", "resolution", "missing",
                                             "missing_description", "split", "seconds", "out_dir",
                                             "gt_uncertainty", "warnings")}
    summary.update(n_images=len(results["images"]), rows=rows, material_contrast=contrast,
                   placement=dataclasses.asdict(results["placement"]))
    warn(results["warnings"])
    emit(summary, _dataset_lines(results, rows, contrast), json_mode=json_mode, quiet=quiet,
         width=132)


def _scheduler_asked_for(scheduler) -> bool:
    """A Dask `scheduler` given on the command line (from TRANSPEC3D_SCHEDULER it applies
    only where there are scenes to distribute)."""
    source = click.get_current_context().get_parameter_source("scheduler")
    return scheduler not in (None, "local") and source is click.core.ParameterSource.COMMANDLINE


def _format(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if value == "inf" or (isinstance(value, float) and math.isinf(value)):
        return "inf"
    return f"{value:.2f}"


def _dataset_lines(results: dict, rows: list[dict], contrast: str | None) -> Iterator:
    """The printed form of a data set's scores, made only when it is printed."""
    yield from _tables(results, rows)
    if contrast:
        yield contrast
    yield _uncertainty_line(results["gt_uncertainty"])
    yield from placement_lines(results["placement"])


def _tables(results: dict, rows: list[dict]) -> list:
    """A rich table per grouping, then where the results are."""
    from rich import box
    from rich.table import Table

    lines = []
    title = (f"{results['method']['name']}, {results['resolution']} resolution, missing: "
             f"{results['missing']}")
    by_class = [row for row in rows if row["group"] == "all"]
    by_group = [row for row in rows
                if row["group"] != "all" and row["region"] in ("all", "ToM", "other")]
    for heading, selected in (("by material class", by_class), ("by split and category", by_group)):
        if not selected:
            continue
        table = Table(title=f"{title} — {heading}", box=box.SIMPLE_HEAD, padding=(0, 1),
                      caption=f"{results['missing_description']}; pooled over pixels;\n"
                              "EPE, RMSE, A95 in px; density, bad-t, D1 in %")
        for column in ("group", "region", "images"):
            table.add_column(column)
        for _, heading_text in _TABLE_METRICS:
            table.add_column(heading_text, justify="right")
        for row in selected:
            group = row["group"] if row["group"] == "all" else f"{row['group']}={row['key']}"
            table.add_row(group, row["region"], str(row["n_images"]),
                          *(_format(row[name]) for name, _ in _TABLE_METRICS))
        lines.append(table)
    lines.append(f"{len(results['images'])} images in {results['seconds']:.1f} s; "
                 f"results: {results['out_dir']}/results.json, results.csv")
    return lines


def _uncertainty_line(summary: dict) -> str:
    """The summary's line on the scored ground truth's own uncertainty."""
    if not summary["available"]:
        return f"ground truth: {summary['note']}"
    bound = ("" if summary["max_px"] is None else
             f"; {summary['excluded_pixels']} px with u > {summary['max_px']:g} px left out")
    without = (f"; {len(summary['scenes_without'])} scene(s) without it"
               if summary["scenes_without"] else "")
    return (f"ground-truth uncertainty u of the {summary['n_pixels']} scored px: median "
            f"{_format_px(summary['median_px'])} px, {_format(summary['uncertain_percent'])} % "
            f"above {summary['uncertain_above_px']:g} px{bound}{without}")


def _format_px(value) -> str:
    """A ground-truth uncertainty, px, to its histogram's resolution (1/1024 px)."""
    return _format(value) if value is None or not math.isfinite(value) else f"{value:.4f}"


def _pair_lines(result: dict) -> list[str]:
    lines = [f"missing predictions: {result['missing']} ({result['missing_description']})"]
    for name, value in result["metrics"].items():
        lines.append(f"{name:>8}  {value if name == 'n_pixels' else _format(value)}")
    return lines


def _evaluate_protocol(dataset, method, predictions, split, resolution, out, png_scale, protocol,
                       gt_invalid, ndisp, max_gt_uncertainty, gt_path, pred_path, json_mode,
                       quiet) -> None:
    """A benchmark's own figures, for one pair or a data set, printed under its metric names."""
    from transpec3d.pipeline import evaluate_protocol

    if gt_path or pred_path:
        if not (gt_path and pred_path) or dataset or method or predictions:
            raise TranspecError(_PAIR_USAGE)
        result = evaluate_protocol.evaluate_pair_protocol(gt_path, pred_path, protocol,
                                                          png_scale=png_scale,
                                                          gt_invalid=gt_invalid, ndisp=ndisp)
        regions = result["regions"]
    elif dataset is None:
        raise TranspecError("give a DATASET with --method or --predictions, or --gt and --pred")
    else:
        with progress_reporter(enabled=not quiet) as progress, naming_options():
            full = evaluate_protocol.evaluate_dataset_protocol(
                dataset, protocol, method=method, predictions=predictions, split=split,
                resolution=resolution, out=out, png_scale=png_scale, progress=progress,
                max_gt_uncertainty=max_gt_uncertainty)
        regions = {region: cell["metrics"] for region, cell in full["summary"].items()}
        result = {key: full[key] for key in ("protocol", "reference", "averaging", "metrics",
                                             "method", "resolution", "split", "seconds",
                                             "out_dir", "gt_uncertainty", "warnings")}
        result.update(n_images=len(full["images"]), regions=regions)
        warn(full["warnings"])
    lines = [f"protocol {protocol} ({result['reference']})"]
    lines.append(f"{'region':>8}  " + "  ".join(f"{name:>10}" for name in result["metrics"]))
    for region, values in regions.items():
        lines.append(f"{region:>8}  " + "  ".join(f"{_format(values[name]):>10}"
                                                    for name in result["metrics"]))
    if "gt_uncertainty" in result:
        lines.append(_uncertainty_line(result["gt_uncertainty"]))
    emit(result, lines, json_mode=json_mode, quiet=quiet)
