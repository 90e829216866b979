"""The Python API: the README's example runs as written (on a short sim time), analyse gives
the keys of 'jbox analyse --json' without touching its input, load_run gives the arrays."""

from __future__ import annotations

import hashlib
import json
import re
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

import plaiting
from plaiting.cli import main

ROOT = Path(__file__).resolve().parent.parent


def _readme_block(heading: str) -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split(f"## {heading}\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert blocks, f"no python block under '## {heading}'"
    return blocks[0]


def test_readme_example_runs(tmp_path, monkeypatch, capsys):
    code = _readme_block("Python API")
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    monkeypatch.chdir(tmp_path)
    real_run = plaiting.run

    def short_run(*args, **kw):  # the example as written, on 0.6 s of simulated time
        kw["sim_time_s"] = 0.6
        return real_run(*args, **kw)

    monkeypatch.setattr(plaiting, "run", short_run)
    exec(compile(code, "README.md", "exec"), {"__name__": "__readme__"})
    assert (tmp_path / "d.h5").exists()
    assert capsys.readouterr().out.strip()  # it prints what it shows


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    from tests.conftest import SMALL

    d = tmp_path_factory.mktemp("api")
    scn = d / "small.toml"
    scn.write_text(SMALL)
    res = plaiting.run(scn, out=d / "run.h5", set={"run.sim_time_s": 1.0, "jbox.width_m": 0.16})
    assert res.status == "complete" and res.steps == 1250
    return d / "run.h5"


def _digest(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def test_analyse_has_the_json_keys_and_leaves_the_file_alone(small_run, capsys):
    before = _digest(small_run)
    m = plaiting.analyse(small_run)
    assert _digest(small_run) == before
    assert main(["analyse", str(small_run), "--json"]) == 0
    js = json.loads(capsys.readouterr().out)
    assert list(m) == list(js)
    assert m.mass_balance == js["mass_balance"] == m["mass_balance"]
    assert m.to_dict().keys() == js.keys()
    assert _digest(small_run) == before
    plaiting.analyse(small_run, only=["bed_tilt"], store=True)
    assert _digest(small_run) == before  # stored beside the run file
    stored = json.loads(Path(f"{small_run}.analysis.json").read_text())
    assert stored["metrics"]["bed_tilt"] == m.bed_tilt


def test_api_cli_and_reports_analyse_through_one_entry_point(small_run, capsys):
    from plaiting.metrics import analyse_run
    from plaiting.report.run_pages import run_metrics

    m = plaiting.analyse(small_run)
    assert "model1d" in m and m["model1d"] == analyse_run(small_run)["model1d"]
    assert main(["analyse", str(small_run), "--json", "--only", "model1d"]) == 0
    js = json.loads(capsys.readouterr().out)
    assert set(js) == {"run", "model1d"}
    assert js["model1d"].keys() == m["model1d"].keys()
    assert "model1d" in run_metrics(small_run, ["bed_tilt", "model1d"])


def test_set_reaches_the_scenario_and_load_run_gives_the_arrays(small_run):
    d = plaiting.load_run(small_run)
    assert d.scenario["jbox"]["width_m"] == 0.16 and d.status == "complete"
    with h5py.File(small_run, "r") as f:
        assert d.n_frames == f["frames/time_s"].shape[0] == 4
        fr = d.frame(-1)
        s, n = f["frames/start"][-1], f["frames/count"][-1]
        np.testing.assert_array_equal(fr.position_m, f["frames/position_m"][s : s + n])
        np.testing.assert_array_equal(d.tow["laid_time_s"], f["tow/laid_time_s"][:])
    assert fr.position_m.shape == (n, 2) and fr.seg_id.dtype == np.int32
    assert [x.index for x in d.frames()] == [0, 1, 2, 3]


def test_bad_input_is_an_input_error(tmp_path):
    from plaiting.errors import InputError

    with pytest.raises(InputError, match="unknown key 'tow.lenght'"):
        plaiting.run(ROOT / "scenarios/scaled_box.toml", out=tmp_path / "x.h5",
                     set={"tow.lenght": 1})
    assert not (tmp_path / "x.h5").exists()


def test_import_plaiting_is_cheap():
    heavy = ("numpy", "h5py", "pymunk", "matplotlib", "numba", "scipy", "dask", "pydantic")
    code = ("import sys, plaiting; print(','.join(sorted({m.split('.')[0] for m in sys.modules}"
            f" & set({heavy!r}))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT).stdout.strip()
    assert out == ""


def test_run_is_the_api_function_after_the_run_loop_module_is_imported():
    import plaiting.sim.run_loop as loop
    from plaiting import api

    assert plaiting.run is api.run and loop.execute
