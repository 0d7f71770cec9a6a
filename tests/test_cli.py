"""The ``marl-tsc`` command dispatches to each module's ``main`` with the same options."""

from __future__ import annotations

import importlib

import pytest

import marl_tsc
from marl_tsc import cli


def test_every_subcommand_is_a_module_with_a_main():
    for name in cli.SUBCOMMANDS:
        assert callable(importlib.import_module(f"marl_tsc.{name}").main), name
    assert set(cli.SUBCOMMANDS) == {"run", "evaluate", "benchmark", "replicate", "sweep", "watch", "presets"}


def test_a_subcommand_gets_every_option_after_its_name(capsys):
    assert cli.main(["presets"]) == 0
    assert capsys.readouterr().out.split()[0] == "city"
    assert cli.main(["presets", "robust"]) == 0
    assert "# preset 'robust' resolved" in capsys.readouterr().out
    assert cli.main(["presets", "nowhere"]) == 2  # the subcommand's own error and exit status
    assert "unknown preset 'nowhere'" in capsys.readouterr().err


def test_help_version_and_an_unknown_subcommand(capsys):
    with pytest.raises(SystemExit) as done:
        cli.main(["--help"])
    assert done.value.code == 0 and "benchmark" in capsys.readouterr().out
    with pytest.raises(SystemExit) as done:
        cli.main(["--version"])
    assert done.value.code == 0 and marl_tsc.__version__ in capsys.readouterr().out
    with pytest.raises(SystemExit) as done:
        cli.main(["bogus"])
    assert done.value.code == 2 and "invalid choice: 'bogus'" in capsys.readouterr().err


def test_run_help_names_the_command(capsys):
    with pytest.raises(SystemExit) as done:
        cli.main(["run", "--help"])
    assert done.value.code == 0 and capsys.readouterr().out.startswith("usage: marl-tsc run")
