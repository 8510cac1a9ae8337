"""The ``transpec3d`` command line: thin wrappers that parse, call one pipeline function
and print a short summary.

Each command lives in its own module of this package as a plain click command;
:mod:`transpec3d.cli.commands` lists them and the group :data:`cli` (defined in
:mod:`transpec3d.cli._group`) imports a command's module when the command is used, so
``from transpec3d.cli import cli`` gives the complete group. Heavy imports (NumPy
kernels, OpenCV) happen inside the commands, so ``--help`` is fast. Summaries:
:mod:`transpec3d.cli._output`. The console script (:func:`entry_point`) exits without the
interpreter's teardown.

Exit status: 0 success, 2 user error (one clear message), 1 internal error, 130 after
Ctrl-C (SIGINT), 143 after SIGTERM (one line on stderr, no traceback).
"""

from __future__ import annotations

import atexit
import os
import sys
import threading

import click

from transpec3d.cli._group import cli
from transpec3d.cli._signals import Terminated, stop_signals_raise
from transpec3d.errors import TranspecError

EXIT_USER_ERROR = 2
EXIT_INTERNAL_ERROR = 1
EXIT_INTERRUPTED = 130  # 128 + SIGINT, the shell's convention

__all__ = ["cli", "entry_point", "main"]


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status instead of raising (for tests)."""
    # Before any command loads NumPy: one OpenBLAS thread in every command's own process.
    # A second one only spins beside a pool's workers or numba's threads, and its start
    # alone costs a short command 30 ms of CPU (see docs/design.md §11).
    import transpec3d.pipeline._one_blas_thread  # noqa: F401

    with stop_signals_raise():
        try:
            cli.main(args=argv, prog_name="transpec3d", standalone_mode=False)
        except TranspecError as error:
            click.echo(f"transpec3d: error: {error}", err=True)
            return EXIT_USER_ERROR
        except Terminated as stop:
            click.echo(f"transpec3d: {stop}", err=True)
            return stop.exit_status
        except (click.exceptions.Abort, KeyboardInterrupt):
            click.echo("transpec3d: interrupted", err=True)
            return EXIT_INTERRUPTED
        except click.UsageError as error:
            # one line, as for every other user error: the option and what is wrong with it
            command = error.ctx.command_path if error.ctx is not None else "transpec3d"
            click.echo(f"{command}: error: {error.format_message()} (see {command} -h)",
                       err=True)
            return error.exit_code
        except click.ClickException as error:
            error.show()
            return error.exit_code
        except click.exceptions.Exit as exit_request:
            return exit_request.exit_code
    return 0


def entry_point() -> None:
    """Console-script entry point: :func:`main`, then :func:`_exit_without_teardown`."""
    _exit_without_teardown(main())


def _exit_without_teardown(status: int) -> None:
    """End the process with `status` as a normal exit would, minus the interpreter's teardown.

    The teardown frees every object of every module one by one, about 20 ms of CPU once
    NumPy is loaded (as long as a short command's reading and writing); the operating
    system frees the memory at once instead. What an exit must do still happens first:
    other threads are joined as at a normal exit, atexit handlers run (a pool's workers
    end) and stdout and stderr are flushed. Files are closed by the commands themselves.
    """
    threading._shutdown()  # what the interpreter's exit runs first: joins non-daemon threads
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe or file: nothing more to deliver
            pass
    os._exit(status)
