"""Small things the command line gets right: a closed pipe, an unknown command, a --set typo
named as such, one -q/--quiet."""

from __future__ import annotations

import subprocess
import sys

import pytest

from plaiting.cli import build_parser, main


def _commands():
    p = build_parser()
    sub = next(a for a in p._actions if a.__class__.__name__ == "_SubParsersAction")
    return p, sub.choices


@pytest.mark.parametrize("argv", [["keys"], ["keys", "--markdown"]])
def test_a_reader_that_goes_away_is_no_traceback(argv):
    # 'jbox keys | head -1': the pipe is closed before jbox writes (it is still importing)
    p = subprocess.Popen([sys.executable, "-m", "plaiting.cli", *argv],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) == 141, err
    assert "Traceback" not in err and "BrokenPipe" not in err, err


def test_an_unknown_command_gets_the_nearest(capsys):
    with pytest.raises(SystemExit) as e:
        main(["analyze", "x.h5"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err == "error: unknown command 'analyze' (jbox): did you mean 'analyse'?\n"
    with pytest.raises(SystemExit):
        main(["rnu"])
    assert "did you mean 'run'?" in capsys.readouterr().err


@pytest.mark.parametrize("item,expect", [
    ("tow.segment_lenght_m=0.02", "did you mean 'segment_length_m'?"),
    ("solver.iterations=0", "invalid value for solver.iterations = 0"),
    ("nodot=1", "section.key=value"),
    ("towx.a=1", "did you mean 'tow'?"),
])
def test_a_set_typo_is_blamed_on_the_set(small_scenario, tmp_path, capsys, item, expect):
    out = tmp_path / "r.h5"
    assert main(["run", str(small_scenario), "-o", str(out), "--set", item]) == 2
    err = capsys.readouterr().err
    assert f"(--set '{item}')" in err and expect in err, err
    assert str(small_scenario) not in err and err.count("\n") == 1
    assert not out.exists()


def test_a_bad_value_in_the_file_is_still_the_file(tmp_path, capsys):
    from tests.conftest import SMALL, write_scenario

    text = SMALL.replace("\nfriction = 0.5", "\nfriction = -1", 1)
    assert text != SMALL
    scn = write_scenario(tmp_path, text)
    assert main(["run", str(scn), "-o", str(tmp_path / "r.h5"), "--set",
                 "run.seed=3"]) == 2
    err = capsys.readouterr().err
    assert f"({scn})" in err and "tow.friction" in err, err


def test_quiet_means_one_thing_in_every_command():
    p, cmds = _commands()
    for name, sp in [("jbox", p), *cmds.items()]:
        acts = sp._option_string_actions
        assert acts["-q"] is acts["--quiet"], f"'{name}' has two different quiet flags"
        assert "warnings and errors only" in acts["-q"].help
