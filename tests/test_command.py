"""The one command line (issue "house, third pass", item 1): every module command is a subcommand of
``python -m famula_lib``, which hands it its arguments; the old module commands stay."""

import subprocess
import sys
from pathlib import Path

import pytest

from famula_lib.experiments.command.cli import build_parser, main
from famula_lib.experiments.command.modules import MODULE_COMMANDS, run_module_command

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", sorted(MODULE_COMMANDS))
def test_every_module_command_is_a_subcommand_that_gets_its_arguments(name, capsys):
    """``python -m famula_lib NAME --help`` (in process) is the module's own help: its parser got ``--help``."""
    with pytest.raises(SystemExit) as exit_:
        main([name, "--help"])
    assert exit_.value.code == 0 and "usage:" in capsys.readouterr().out


def test_the_subcommands_are_listed_and_an_unknown_one_is_named():
    shown = build_parser().format_help()
    assert all(name in shown for name in MODULE_COMMANDS)
    with pytest.raises(ValueError, match="the module commands are"):
        run_module_command("nope", [])


def test_a_module_command_through_the_public_command_line_and_its_old_alias():
    """The same command two ways, as subprocesses: the subcommand and the module's own entry point print one help."""
    new = subprocess.run([sys.executable, "-m", "famula_lib", "provenance", "--help"], capture_output=True,
                         text=True, cwd=REPO, check=False)
    old = subprocess.run([sys.executable, "-m", "famula_lib.experiments.runs.provenance", "--help"],
                         capture_output=True, text=True, cwd=REPO, check=False)
    assert new.returncode == old.returncode == 0
    assert "--check" in new.stdout and new.stdout == old.stdout
    bad = subprocess.run([sys.executable, "-m", "famula_lib", "migrate-specs", "--nope"], capture_output=True,
                         text=True, cwd=REPO, check=False)
    assert bad.returncode == 2 and "unrecognized arguments: --nope" in bad.stderr
