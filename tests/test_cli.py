import re
import subprocess
import sys

from evoskill.cli import main


def test_help_lists_every_subcommand():
    result = subprocess.run(
        [sys.executable, "-m", "evoskill.cli", "--help"], capture_output=True, text=True, check=True
    )
    for command in ["simulate", "landscape", "run", "export", "decode", "classify", "evaluate", "report"]:
        assert command in result.stdout


def test_bad_dataset_errors_are_printed_not_raised(tmp_path, capsys):
    (tmp_path / "out").mkdir()
    assert main(["simulate", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("evoskill simulate: error:") and "already exists" in err


def test_an_interrupt_outside_a_search_is_a_message_not_a_traceback(monkeypatch, capsys):
    import evoskill.data.simulate as simulate

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(simulate, "write_robonaut", interrupted)
    assert main(["simulate", "somewhere"]) == 130
    assert capsys.readouterr().err == "evoskill simulate: interrupted\n"


WORKFLOW = ["simulate", "landscape", "run", "resume", "status", "explain", "export", "decode", "classify",
            "evaluate", "report"]


def test_help_lists_the_commands_in_the_order_of_the_workflow():
    result = subprocess.run(
        [sys.executable, "-m", "evoskill.cli", "--help"], capture_output=True, text=True, check=True
    )
    listed = [line.split()[0] for line in result.stdout.splitlines() if re.match(r"    \S", line)]
    assert listed == WORKFLOW


def test_every_command_has_a_description_an_example_and_help_for_each_argument():
    from evoskill.cli import build_parser

    parser = build_parser()
    (commands,) = [a for a in parser._actions if a.dest == "command"]
    assert list(commands.choices) == WORKFLOW
    for name, command in commands.choices.items():
        assert command.description and command.epilog.startswith("example:\n  evoskill " + name), name
        for action in command._actions:
            assert action.help, (name, action.dest)
