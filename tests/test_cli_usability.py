"""The command line tells you what it does: --version, help with defaults and descriptions
and no markup, common flags after the command, status lines and a log file off a terminal,
analyse output for people, keys, export, nearest-name hints."""

from __future__ import annotations

import hashlib
import json
import re

import h5py
import pytest

from plaiting.cli import build_parser, main
from plaiting.metrics_text import format_metrics, format_number


def _subparsers():
    p = build_parser()
    sub = next(a for a in p._actions if a.__class__.__name__ == "_SubParsersAction")
    return p, sub.choices


def test_every_command_has_a_description_and_plain_help():
    p, cmds = _subparsers()
    for name, sp in cmds.items():
        assert sp.description, f"'jbox {name}' has no description"
        text = sp.format_help()
        for mark in ("``", ":func:", ":class:", ":mod:", ":data:"):
            assert mark not in text, f"'jbox {name} --help' shows {mark}"
    assert "``" not in p.format_help()


def test_help_shows_defaults():
    _, cmds = _subparsers()

    def text(name):
        return " ".join(cmds[name].format_help().split())

    assert "(default: 30.0)" in text("run")
    assert "(default: 625)" in text("bench")
    assert "(default: None)" not in text("run")


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert re.match(r"jbox \d+\.\d+", capsys.readouterr().out)


def test_debug_and_quiet_work_after_the_command(tmp_path, capsys):
    missing = str(tmp_path / "none.h5")
    assert main(["analyse", missing]) == 2
    from dem.io.reader import RunFileError

    # --debug re-raises the exit-2 error (a missing run file is the checked reader's)
    with pytest.raises(RunFileError, match="no such file"):
        main(["analyse", missing, "--debug"])
    with pytest.raises(RunFileError, match="no such file"):
        main(["--debug", "analyse", missing])


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    from tests.conftest import SMALL

    d = tmp_path_factory.mktemp("cli")
    (d / "small.toml").write_text(SMALL)
    return d


def test_status_lines_off_a_terminal_and_in_the_log_file(small_run, capsys):
    d = small_run
    log = d / "run.log"
    assert main(["run", str(d / "small.toml"), "-o", str(d / "r.h5"), "--status-every",
                 "1e-9", "--log", str(log), "--set", "run.sim_time_s=1.0"]) == 0
    err = capsys.readouterr().err
    status = [x for x in err.splitlines() if x.startswith("t = ")]
    assert len(status) > 4  # by wall time, not only at the 4 frames (1250 steps: up to 25)
    assert re.match(r"t = \d+\.\d/1\.0 s \(\d+ %\), \d+ segments, \d+ steps/s, ETA .+, "
                    r"worst guard \w+ at \d+ % of its limit", status[-1])
    text = log.read_text()
    assert "INFO jbox: run " in text and "INFO jbox: t = " in text
    assert "INFO jbox: complete: 1250 steps, 1.00 s simulated in " in text  # the end line
    with h5py.File(d / "r.h5", "r") as f:
        import json

        v = json.loads(f.attrs["versions"])
    assert v["command_line"].startswith("jbox run ") and "numba" in v and "dask" in v
    # -q: no status lines, no summary
    assert main(["run", str(d / "small.toml"), "-o", str(d / "q.h5"), "-q", "--status-every",
                 "1e-9", "--set", "run.sim_time_s=0.5"]) == 0
    out = capsys.readouterr()
    assert out.out == "" and "t = " not in out.err


def test_analyse_reads_only_and_prints_for_people(small_run, capsys):
    run = small_run / "r.h5"
    before = hashlib.sha256(run.read_bytes()).hexdigest()
    assert main(["analyse", str(run)]) == 0
    text = capsys.readouterr().out
    assert hashlib.sha256(run.read_bytes()).hexdigest() == before
    assert "{" not in text and "[mass_balance]" in text
    for num in re.findall(r"(?<![\w.])-?\d+\.\d+(?:e[-+]\d+)?", text):
        mantissa = num.lstrip("-").split("e")[0].replace(".", "").lstrip("0")
        assert len(mantissa) <= 4, f"{num}: more than 4 significant digits"
    assert main(["analyse", str(run), "--store", "--only", "bed_tilt"]) == 0
    assert hashlib.sha256(run.read_bytes()).hexdigest() == before  # stored beside it
    assert "bed_tilt" in json.loads((small_run / "r.h5.analysis.json").read_text())["metrics"]


def test_format_number_digits():
    assert format_number(0.123456789) == "0.1235"
    assert format_number(3.0) == "3" and format_number(12) == "12"
    assert format_number(1.23456e-7) == "1.235e-07"
    assert format_number(None) == "n/a" and format_number(float("nan")) == "n/a"
    out = format_metrics({"a": {"b": [1.0, 2.5, 3.0], "c": {"d": 0.5}}, "e": "x"})
    assert [" ".join(x.split()) for x in out.splitlines()] == [
        "[a]", "b 3 values, 1 to 3", "c:", "d 0.5", "e x"]
    assert out.splitlines()[3].startswith("    d")  # nested one more level
    assert "1 measured, 2 to 2" in format_metrics({"s": [None, 2.0]})


def test_keys_and_export(small_run, capsys):
    assert main(["keys", "tow"]) == 0
    out = capsys.readouterr().out
    assert "tow.segment_length_m" in out and "jbox.width_m" not in out
    assert main(["keys", "towe"]) == 2
    assert "did you mean 'tow'?" in capsys.readouterr().err
    run = small_run / "r.h5"
    assert main(["export", str(run), "-o", str(small_run / "r.vtkhdf")]) == 0
    assert "-> " in capsys.readouterr().out
    assert main(["export", str(run), "-o", str(small_run / "r.vtkhdf")]) == 2  # exists


@pytest.mark.parametrize("key,hint", [("tow.lenght", "segment_length_m"),
                                      ("jbox.widht", "width_m"),
                                      ("run.sim_time", "sim_time_s")])
def test_misspelt_key_names_the_nearest(small_run, capsys, key, hint):
    assert main(["run", str(small_run / "small.toml"), "-o", str(small_run / "x.h5"),
                 "--set", f"{key}=1"]) == 2
    err = capsys.readouterr().err
    assert f"did you mean '{hint}'?" in err and "valid names" not in err


def test_every_single_typo_of_every_key_finds_it():
    from plaiting.errors import nearest
    from plaiting.scenario import SECTIONS

    for section, model in SECTIONS.items():
        keys = list(model.model_fields)
        for k in keys:
            for i in range(1, len(k) - 1):
                for typo in (k[:i] + k[i + 1] + k[i] + k[i + 2:], k[:i] + k[i + 1:]):
                    if typo in keys:
                        continue
                    hint = nearest(typo, keys)
                    assert hint.startswith("did you mean") and f"'{k}'" in hint, \
                        (section, typo, hint)
