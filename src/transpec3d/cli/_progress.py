"""Progress of long steps on the terminal: what runs, a bar, M/N, percentage, time remaining.

Pipeline functions take an optional ``progress(stage, done, total)`` callback, one and the
same signature everywhere: `stage` (str) says what is under way (or what just finished),
`done` (int) how many of `total` units of work are finished, `total` (int, or None while
unknown) how many there are. Library code never prints; a command turns the calls into a
bar with :func:`progress_reporter`.

The bar goes to stderr, and only when stderr is a terminal: piped or redirected output
stays free of it, on stdout and on stderr. ``--quiet`` turns it off too.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator

#: ``progress(stage, done, total)``, see the module docstring.
ProgressCallback = Callable[[str, int, "int | None"], None]


def _ignore(stage: str, done: int, total: int | None) -> None:
    """The callback when nothing is shown."""


@contextlib.contextmanager
def progress_reporter(enabled: bool = True) -> Iterator[ProgressCallback]:
    """A ``progress(stage, done, total)`` callback that draws a bar on stderr.

    Parameters
    ----------
    enabled : bool
        False (``--quiet``) shows nothing. Nothing is shown either when stderr is not a
        terminal.

    Yields
    ------
    callable
        ``progress(stage, done, total)``; the bar is removed when the block ends.

    Examples
    --------
    >>> with progress_reporter(enabled=False) as progress:
    ...     for done in range(3):
    ...         progress(f"scene {done}", done, 3)
    """
    if not (enabled and sys.stderr.isatty()):
        yield _ignore
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TaskProgressColumn,
        TextColumn,
        TimeRemainingColumn,
    )

    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TaskProgressColumn(), TimeRemainingColumn())
    # Two redraws a second are enough for work counted in scenes, and rich's default ten
    # cost the busy cores 16 ms of CPU a second.
    with Progress(*columns, console=Console(stderr=True), transient=True,
                  refresh_per_second=2) as bar:
        task = bar.add_task("", total=None)

        def progress(stage: str, done: int, total: int | None) -> None:
            bar.update(task, description=stage, completed=done, total=total)

        yield progress
