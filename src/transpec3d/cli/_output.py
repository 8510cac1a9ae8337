"""How a command prints its summary: text for people, one JSON document for programs.

Every command that ends with a summary is decorated with :func:`summary_options`, which
adds ``--json`` and ``--quiet`` and passes them as the parameters ``json_mode`` and
``quiet``; the command builds its summary as a dict (plain values: the CLI converts the
pipeline's result objects) and its text lines, and hands both to :func:`emit`. Progress
bars and status messages go to stderr and are off when ``quiet`` is true. Warnings and
errors always go to stderr, so stdout holds the summary alone.

In the JSON document a number without a finite value is ``null``: NaN means undefined (a
median over no pixels, say) and ±inf unbounded (e.g. A95 when more than 5 % of the
predictions are missing); the text output shows "–" and "inf" for them.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping

import click

JSON_HELP = ("Print the summary as one JSON document on stdout, nothing else there; numbers "
             "without a finite value (undefined, or infinite) are null.")
QUIET_HELP = "No summary and no progress on the terminal (warnings and errors still show)."


def summary_options(command):
    """Add ``--json`` (parameter ``json_mode``) and ``--quiet`` to a click command.

    Examples
    --------
    >>> @click.command()
    ... @summary_options
    ... def hello(json_mode, quiet):
    ...     emit({"greeting": "hello"}, ["hello"], json_mode=json_mode, quiet=quiet)
    """
    command = click.option("-q", "--quiet", is_flag=True, help=QUIET_HELP)(command)
    return click.option("--json", "json_mode", is_flag=True, help=JSON_HELP)(command)


def emit(summary: Mapping, lines: Iterable, *, json_mode: bool, quiet: bool,
         width: int = 100) -> None:
    """Print a command's summary on stdout: as JSON, as text, or (quiet) not at all.

    Parameters
    ----------
    summary : mapping
        The summary as plain values (dicts, lists, str, numbers, paths, NumPy scalars).
    lines : iterable
        The text form: each item a str (printed as it is) or a rich renderable such as a
        table. Ignored with `json_mode` or `quiet`, so a generator of the lines runs only
        when they are printed (rich's tables cost a process 60 ms of imports).
    json_mode, quiet : bool
        The ``--json`` and ``--quiet`` flags; `json_mode` wins.
    width : int
        Characters per line for rich renderables when stdout is not a terminal.

    Examples
    --------
    >>> emit({"scenes": 2, "median_px": float("nan")}, ["2 scenes"], json_mode=True,
    ...      quiet=False)
    {"scenes": 2, "median_px": null}
    """
    if json_mode:
        click.echo(to_json(summary))
        return
    if quiet:
        return
    console = None
    for line in lines:
        if isinstance(line, str):
            click.echo(line)
            continue
        if console is None:
            from rich.console import Console

            probe = Console()
            console = Console(width=None if probe.is_terminal else width)
        console.print(line)


def warn(messages: Iterable[str]) -> None:
    """Print each of a command's warnings on stderr as ``warning: ...`` (also with ``--json``
    and ``--quiet``: stdout keeps the summary alone).

    Examples
    --------
    >>> warn([])  # nothing to say, nothing printed
    """
    for message in messages:
        click.echo(f"warning: {message}", err=True)


def to_json(summary: Mapping) -> str:
    """One line of strict JSON (no NaN or Infinity) for :func:`json_safe` of `summary`.

    Examples
    --------
    >>> to_json({"a95": float("inf"), "files": 3})
    '{"a95": null, "files": 3}'
    """
    import json  # only for --json

    return json.dumps(json_safe(summary), allow_nan=False, ensure_ascii=False)


def json_safe(value):
    """`value` with plain JSON types only: non-finite floats become None, NumPy scalars and
    arrays Python numbers and lists, paths strings, tuples lists.

    Examples
    --------
    >>> import numpy as np
    >>> json_safe({"d": np.float32(0.5), "e": [np.inf, np.int64(3)], "f": (1, float("nan"))})
    {'d': 0.5, 'e': [None, 3], 'f': [1, None]}
    """
    if isinstance(value, Mapping):
        return {str(key): json_safe(item) for key, item in value.items()}
    if isinstance(value, (str, bool)) or value is None:
        return value
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if hasattr(value, "tolist"):  # NumPy scalars and arrays
        return json_safe(value.tolist())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (list, tuple)):
        return [json_safe(item) for item in value]
    return value
