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
