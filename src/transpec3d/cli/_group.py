"""The ``transpec3d`` click group; its commands are imported when they are used."""

from __future__ import annotations

import importlib

import click

from transpec3d import __version__
from transpec3d.cli.commands import COMMANDS


class _LazyGroup(click.Group):
    """A group whose commands (:data:`transpec3d.cli.commands.COMMANDS`) are imported on
    first use: ``transpec3d project`` imports the project command's module alone."""

    def list_commands(self, ctx) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx, cmd_name: str):
        if cmd_name not in self.commands and cmd_name in COMMANDS:
            module, _, attribute = COMMANDS[cmd_name].partition(":")
            self.add_command(getattr(importlib.import_module(module), attribute), cmd_name)
        return self.commands.get(cmd_name)


@click.group(cls=_LazyGroup,
             context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100},
             epilog="\b\nExample: transpec3d demo --out demo_out")
@click.version_option(__version__, prog_name="transpec3d")
def cli() -> None:
    """Ground-truth disparity for transparent, translucent and specular objects.

    A thermal reference 3D sensor scans the object, a rotary table turns it to face a
    stereo sensor, and transpec3d carries every reference point into the stereo sensor's
    rectified images and rasterises it densely (TMRP).
    """
