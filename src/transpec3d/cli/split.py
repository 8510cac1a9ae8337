"""``transpec3d split``: balanced train/val/test split with every object in one split."""

from __future__ import annotations

import click

from transpec3d.cli._options import Domain, build, option
from transpec3d.cli._output import emit, summary_options, warn

_SPLIT = "transpec3d.pipeline.split"


@click.command("split")
@click.argument("dataset", type=click.Path(file_okay=False))
@option("--ratios", nargs=3, type=float, default=Domain(_SPLIT, "DEFAULT_RATIOS"),
        show_default=True, help="Shares of train, val and test.")
@option("--seed", type=int, default=Domain(_SPLIT, "SplitParams.seed"), show_default=True,
        help="Seed of the order among equally large object groups.")
@summary_options
def split_command(dataset, ratios, seed, json_mode, quiet):
    """Split DATASET: writes splits/{train,val,test}.txt and the manifest's split fields.

    \b
    Example: transpec3d split dataset --ratios 0.7 0.2 0.1 --seed 0
    """
    from transpec3d.pipeline.split import SplitParams, split_dataset

    result = split_dataset(dataset, build(SplitParams, ratios=ratios, seed=seed))
    warn(result.warnings)
    summary = {"dataset": dataset, "ratios": result.ratios, "splits": result.splits,
               "achieved": result.achieved, "counts": result.counts,
               "object_groups": len(result.groups), "warnings": result.warnings}
    emit(summary, _summary_lines(result, dataset), json_mode=json_mode, quiet=quiet)


def _summary_lines(result, dataset):
    """The achieved split as a table, made only when it is printed."""
    from rich import box
    from rich.table import Table

    from transpec3d.dataset.split import SPLIT_NAMES

    targets = " / ".join(f"{100 * r:.1f}" for r in result.ratios)
    table = Table(title=f"achieved split (target {targets} %)", box=box.SIMPLE_HEAD)
    table.add_column("category")
    table.add_column("scenes", justify="right")
    for name in SPLIT_NAMES:
        table.add_column(f"{name} %", justify="right")
    for key, shares in result.achieved.items():
        table.add_row(key, str(sum(result.counts[key].values())),
                      *(f"{100 * shares[name]:.1f}" for name in SPLIT_NAMES))
    yield table
    yield f"{len(result.groups)} object group(s); lists in {dataset}/splits/"
