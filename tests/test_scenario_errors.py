"""Bad input: one line 'error: ...' naming the key and the fix, exit 2, no output touched."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from plaiting.cli import main
from tests.conftest import SMALL


def _run_cli(args: list[str], capsys) -> tuple[int, str]:
    code = main(args)
    err = capsys.readouterr().err
    return code, err


def _edit(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new)


CASES = [
    ("wrong type", ("width_m = 0.15", 'width_m = "wide"'), "jbox.width_m"),
    ("unknown key", ("friction = 0.5", "frictoin = 0.5"), "did you mean 'friction'"),
    ("unknown section", ("[puller]", "[pullr]"), "did you mean 'puller'"),
    ("negative width", ("width_m = 0.15", "width_m = -0.15"), "jbox.width_m"),
    ("zero dt", ("dt_s = 0.0008", "dt_s = 0.0"), "solver.dt_s"),
    ("zero inner radius", ("inner_radius_m = 0.05", "inner_radius_m = 0.0"),
     "jbox.inner_radius_m"),
    ("tow thicker than duct", ("thickness_m = 0.004", "thickness_m = 0.05"), "tow.thickness_m"),
    ("bad toml", ("[run]", "[run"), "not valid TOML"),
]


@pytest.mark.parametrize("name,edit,expect", CASES, ids=[c[0] for c in CASES])
def test_bad_scenario_is_one_line_exit_2_and_no_output(tmp_path, capsys, name, edit, expect):
    scn = tmp_path / "bad.toml"
    scn.write_text(_edit(SMALL, *edit))
    out = tmp_path / "run.h5"
    code, err = _run_cli(["run", str(scn), "-o", str(out)], capsys)
    assert code == 2
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert expect in err
    assert not out.exists() and not Path(str(out) + ".partial").exists()


def test_set_override_goes_through_validation(small_scenario, tmp_path, capsys):
    out = tmp_path / "run.h5"
    code, err = _run_cli(["run", str(small_scenario), "-o", str(out), "--set",
                          "tow.segment_lenght_m=0.02"], capsys)
    assert code == 2 and "did you mean 'segment_length_m'" in err
    code, err = _run_cli(["run", str(small_scenario), "-o", str(out), "--set",
                          "solver.iterations=0"], capsys)
    assert code == 2 and "solver.iterations" in err
    code, err = _run_cli(["run", str(small_scenario), "-o", str(out), "--set", "nodot=1"],
                         capsys)
    assert code == 2 and "section.key=value" in err
    assert not out.exists()


def test_missing_and_unreadable_files(tmp_path, capsys):
    out = tmp_path / "run.h5"
    code, err = _run_cli(["run", str(tmp_path / "nope.toml"), "-o", str(out)], capsys)
    assert code == 2 and "scenario file not found" in err
    d = tmp_path / "adir.toml"
    d.mkdir()
    code, err = _run_cli(["run", str(d), "-o", str(out)], capsys)
    assert code == 2 and "cannot read scenario file" in err
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xff\xfe\x00\x01")
    code, err = _run_cli(["run", str(binary), "-o", str(out)], capsys)
    assert code == 2 and err.startswith("error: ")
    assert not out.exists()


def test_existing_output_needs_force(small_scenario, tmp_path, capsys):
    out = tmp_path / "run.h5"
    out.write_bytes(b"precious")
    code, err = _run_cli(["run", str(small_scenario), "-o", str(out)], capsys)
    assert code == 2 and "--force" in err
    assert out.read_bytes() == b"precious"


def test_unstable_step_is_refused_with_the_limit(small_scenario, tmp_path, capsys):
    out = tmp_path / "run.h5"
    code, err = _run_cli(["run", str(small_scenario), "-o", str(out), "--set",
                          "solver.dt_s=0.005"], capsys)
    assert code == 2 and "tunnelling limit" in err and "solver.substeps >=" in err
    assert not out.exists()


@pytest.mark.parametrize("sets,expect", [
    (["level_control.target_height_m=0.25"], "level_control.target_height_m"),
    (["puller.start=tied"], "puller.start"),
    (["solver.substeps=\"some\""], "solver.substeps"),
], ids=["level target above the outlet", "unknown start mode", "substeps neither int nor auto"])
def test_level_and_start_mode_errors(small_scenario, tmp_path, capsys, sets, expect):
    out = tmp_path / "run.h5"
    args = ["run", str(small_scenario), "-o", str(out)]
    for s in sets:
        args += ["--set", s]
    code, err = _run_cli(args, capsys)
    assert code == 2 and err.startswith("error: ") and expect in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_auto_substeps_meet_the_scene_limits(small_scenario):
    import math

    from plaiting.scenario import load
    from plaiting.sim.model import AUTO_SUBSTEP_MARGIN, compile_model, stability_limits

    scn = load(small_scenario, ["solver.dt_s=0.005", "solver.substeps=\"auto\""])
    m = compile_model(scn)  # refused with substeps = 1 (test above); auto makes it stable
    lim = min(stability_limits(scn).values())
    n = m.solver.substeps
    assert 0.005 / n <= AUTO_SUBSTEP_MARGIN * lim < 0.005 / (n - 1)  # the fewest that do
    assert compile_model(load(small_scenario, ["solver.substeps=\"auto\""])).solver.substeps \
        == max(1, math.ceil(0.0008 / (AUTO_SUBSTEP_MARGIN * lim)))


def test_no_traceback_from_the_real_command(tmp_path):
    out = tmp_path / "run.h5"
    p = subprocess.run([sys.executable, "-m", "plaiting.cli", "run", str(tmp_path / "x.toml"),
                        "-o", str(out)], capture_output=True, text=True)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and p.stderr.startswith("error: ")


def test_analyse_bad_file(tmp_path, capsys):
    junk = tmp_path / "junk.h5"
    junk.write_text("not hdf5")
    code, err = _run_cli(["analyse", str(junk)], capsys)
    assert code == 2 and "not a readable jbox run file (not an HDF5 file)" in err
    assert err.count("\n") == 1 and str(junk) in err
    code, err = _run_cli(["analyse", str(tmp_path / "none.h5")], capsys)
    assert code == 2 and "(no such file): check the path" in err


def test_analyse_unknown_analyser_is_one_line(tmp_path, capsys):
    code, err = _run_cli(["analyse", str(tmp_path / "x.h5"), "--only", "bed_tlt"], capsys)
    assert code == 2 and "did you mean 'bed_tilt'" in err
