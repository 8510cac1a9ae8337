"""The ``transpec3d`` command line: thin wrappers that parse, call one pipeline function
and print a short summary.

Each command lives in its own module of this package and is registered on :data:`cli`
below. Heavy imports (NumPy kernels, OpenCV) happen inside the commands, so ``--help`` is
fast. Exit status: 0 success, 2 user error (one clear message), 1 internal error.
"""

from __future__ import annotations

import sys

import click

from transpec3d import __version__
from transpec3d.errors import TranspecError

EXIT_USER_ERROR = 2
EXIT_INTERNAL_ERROR = 1


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(__version__, prog_name="transpec3d")
def cli() -> None:
    """Ground-truth disparity for transparent, translucent and specular objects.

    A thermal reference 3D sensor scans the object, a rotary table turns it to face a
    stereo sensor, and transpec3d carries every reference point into the stereo sensor's
    rectified images and rasterises it densely (TMRP).
    """


def _register_commands() -> None:
    from transpec3d.cli import commands  # noqa: F401  (importing registers them)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status instead of raising (for tests)."""
    _register_commands()
    try:
        cli.main(args=argv, prog_name="transpec3d", standalone_mode=False)
    except TranspecError as error:
        click.echo(f"transpec3d: error: {error}", err=True)
        return EXIT_USER_ERROR
    except click.exceptions.Abort:
        click.echo("transpec3d: aborted", err=True)
        return EXIT_USER_ERROR
    except click.ClickException as error:
        error.show()
        return error.exit_code
    except click.exceptions.Exit as exit_request:
        return exit_request.exit_code
    except KeyboardInterrupt:
        click.echo("transpec3d: interrupted", err=True)
        return 130
    return 0


def entry_point() -> None:
    """Console-script entry point."""
    sys.exit(main())
