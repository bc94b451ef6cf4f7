"""``efw`` exit statuses: bad input (InputError) is one line and status 2; any other exception is
a bug, shown with its traceback, status 1."""
from pathlib import Path

from efw_ros.cli import modes, response
from efw_ros.cli.main import main
from efw_ros.core.errors import InputError

ROOT = Path(__file__).resolve().parents[1]


def test_input_error_is_one_line_and_status_2(monkeypatch, capsys):
    def bad(args):
        raise InputError("--config", "no such file:\n  wing.yaml")

    monkeypatch.setattr(modes, "run", bad)
    assert main(["modes"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.splitlines() == ["efw modes: error: --config: no such file: wing.yaml"]


def test_any_other_exception_is_a_bug_with_traceback_and_status_1(monkeypatch, capsys):
    def broken(args):
        raise RuntimeError("the closed form lost a mode")

    monkeypatch.setattr(modes, "run", broken)
    assert main(["modes"]) == 1
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "RuntimeError: the closed form lost a mode" in err
    assert "in broken" in err                          # the frame that raised is shown
    assert "efw modes: error:" not in err              # not reported as bad input


def test_a_plain_value_error_is_not_bad_input(monkeypatch, capsys):
    """Only InputError is bad input: a ValueError from inside the code is a bug (it used to be
    reported as 'bad input' with status 2)."""
    monkeypatch.setattr(response, "run", lambda args: int("not a number"))
    assert main(["response", "--modes", "x.yaml"]) == 1
    assert "ValueError: invalid literal for int()" in capsys.readouterr().err


def test_unwritable_output_is_bad_input(tmp_path, capsys):
    target = tmp_path / "no" / "such" / "dir" / "out.csv"
    assert main(["response", "--modes", str(ROOT / "config" / "paper_modes.yaml"), "--t-end", "0.01",
                 "--csv", str(target)]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"efw response: error: --csv: cannot write {target}: No such file or directory"]

