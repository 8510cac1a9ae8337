"""``transpec3d demo`` (interim): project the built-in example cloud with TMRP."""

from __future__ import annotations

import click

from transpec3d.cli import cli


@cli.command("demo")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="demo_out",
              show_default=True, help="Folder for the example cloud and its projections.")
def demo_command(out_dir):
    """Generate the example raster cloud (696x534) and project it into 1680x1304.

    Writes the cloud as PLY, the TMRP disparity as PFM and 16-bit PNG, and a colour
    preview (turbo, no value black); prints timings and the valid-pixel fraction.
    """
    from transpec3d.pipeline.project import project_example

    result = project_example(out_dir)
    projection = result.projection
    click.echo(f"example cloud: {projection.points} points -> {result.ply} "
               f"({result.generate_seconds * 1000:.0f} ms)")
    timings = ", ".join(f"{stage} {seconds * 1000:.0f} ms"
                        for stage, seconds in projection.timings.items())
    click.echo(f"TMRP (max filter) into {projection.shape[1]}x{projection.shape[0]}: "
               f"{100 * projection.valid_fraction:.1f} % valid pixels ({timings})")
    for path in (result.pfm, result.png, result.preview):
        click.echo(f"wrote {path}")
