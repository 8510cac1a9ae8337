"""One option, one name: shared options are spelled alike, old spellings work but stay hidden,
choices come from the domain's constants."""

import re

import click
import pytest
from click.testing import CliRunner

from transpec3d.cli import cli, main
from transpec3d.raster.tmrp import RASTER_FILTERS

ALIASES = {("annotate", "--max-jump"): "--max-value-jump",
           ("annotate", "--relative-jump"): "--relative-value-jump",
           ("project", "--max-jump"): "--max-value-jump",
           ("project", "--relative-jump"): "--relative-value-jump",
           ("project", "--output"): "--out",
           ("simulate", "--rig"): "--rig-config"}


def options_of(command_name: str) -> dict[str, click.Option]:
    return {name: parameter for parameter in cli.get_command(None, command_name).params
            if isinstance(parameter, click.Option) for name in parameter.opts}


@pytest.mark.parametrize("command, alias", sorted(ALIASES))
def test_an_old_spelling_is_the_same_option_and_hidden_from_help(command, alias):
    options = options_of(command)
    assert options[alias] is options[ALIASES[command, alias]]
    help_text = CliRunner().invoke(cli, [command, "--help"], terminal_width=100).output
    def shown(name):
        return re.search(rf"(?<![\w-]){name}(?![\w-])", help_text) is not None

    assert shown(ALIASES[command, alias]) and not shown(alias)


def test_every_command_writing_somewhere_named_takes_o_out():
    for command in ("annotate", "calibrate", "demo", "evaluate", "project", "report"):
        options = options_of(command)
        assert options["-o"] is options["--out"] is options["--output"], command
        assert options["-o"].name == "out", command


def test_shared_options_have_the_same_choices_as_the_code():
    for command in ("annotate", "project"):
        options = options_of(command)
        assert tuple(options["--raster-filter"].type.choices) == RASTER_FILTERS
        assert options["--max-value-jump"].name == "max_value_jump"
        assert options["--relative-value-jump"].name == "relative_value_jump"


def test_a_usage_error_is_one_line(tmp_path, capsys):
    assert main(["project", str(tmp_path / "in.ply"), "-W", "2", "-H", "x",
                 "-o", str(tmp_path / "out.pfm")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "'-H'" in err and "Traceback" not in err
    assert not (tmp_path / "out.pfm").exists()
