import subprocess
import sys

import pytest

from evoskill.cli import automaton, main

NOT_BUILT = {**automaton.COMMANDS}  # commands still answering "not built yet"


def test_help_lists_every_subcommand():
    result = subprocess.run(
        [sys.executable, "-m", "evoskill.cli", "--help"], capture_output=True, text=True, check=True
    )
    for command in ["simulate", "landscape", "run", "export", "decode", "report"]:
        assert command in result.stdout


@pytest.mark.parametrize("command", sorted(NOT_BUILT))
def test_commands_not_built_yet_say_so(command, capsys):
    assert main([command]) == 2
    assert "not built yet" in capsys.readouterr().err


def test_bad_dataset_errors_are_printed_not_raised(tmp_path, capsys):
    (tmp_path / "out").mkdir()
    assert main(["simulate", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("evoskill simulate: error:") and "already exists" in err
