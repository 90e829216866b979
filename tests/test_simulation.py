"""plaiting.Simulation: a run stepped from Python writes the run file 'jbox run' writes, reads
its state as arrays, and runs callbacks that change the nip speed."""

from __future__ import annotations

import re
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import SMALL, write_scenario

import plaiting
from plaiting.errors import InputError
from plaiting.sim.run_loop import execute, load_model

ROOT = Path(__file__).resolve().parents[1]
SHORT = SMALL.replace("sim_time_s = 2.0", "sim_time_s = 0.6")


def _datasets(path):
    out = {}
    with h5py.File(path) as f:
        f.visititems(lambda n, o: out.__setitem__(n, o[()].tobytes())
                     if isinstance(o, h5py.Dataset) else None)
        attrs = {k: str(f.attrs[k]) for k in ("scenario_toml", "seed", "status", "steps")}
    return out, attrs


def test_stepped_run_saves_the_file_jbox_run_writes(tmp_path):
    scn = write_scenario(tmp_path, SHORT)
    execute(load_model(scn), str(tmp_path / "a.h5"))
    sim = plaiting.Simulation(scn)
    sim.step(100)
    sim.run(0.6 - sim.time_s)  # in two calls, to the scenario's end
    assert sim.step_index == sim.end_step == 750
    sim.save(tmp_path / "b.h5")
    (da, aa), (db, ab) = _datasets(tmp_path / "a.h5"), _datasets(tmp_path / "b.h5")
    assert aa == ab and set(da) == set(db)
    assert all(da[k] == db[k] for k in da), [k for k in da if da[k] != db[k]]


def test_state_as_arrays_and_limits(tmp_path):
    sim = plaiting.Simulation(SHORT)  # TOML text
    sim.run(0.3)
    a = sim.arrays()
    n = sim.n_segments
    assert a["position_m"].shape == (n, 2) and a["angle_rad"].shape == (n,)
    assert np.array_equal(a["seg_id"], np.sort(a["seg_id"]))
    forces = sim.wall_forces_N()
    assert set(forces) >= {"inlet_inner", "inlet_outer"} and forces["inlet_inner"].shape == (2,)
    with pytest.raises(InputError, match="past run.sim_time_s"):
        sim.run(10.0)
    sim.close()


def test_a_callback_sets_the_nip_speed(tmp_path):
    seen = []

    def law(s):  # a custom pull-off law: the nip at 0.8 U, logged
        s.nip_speed_m_per_s = 0.8 * s.feed_speed_m_per_s
        seen.append(s.time_s)

    sim = plaiting.Simulation(SHORT, set={"puller.start_outlet_height_m": 0.0})
    sim.every(seconds=0.2, fn=law)
    sim.run(0.6)
    assert seen == pytest.approx([0.2, 0.4, 0.6])
    assert sim.nip_speed_m_per_s == pytest.approx(0.4)
    sim.close()


def test_readme_example_runs(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text()
    m = re.search(r"<!-- simulation-example -->\s*```python\n(.*?)```", text, re.S)
    assert m, "README lost its Simulation example"
    code = m.group(1)
    assert len(code.strip().splitlines()) <= 10
    monkeypatch.chdir(tmp_path)
    code = code.replace('"scenarios/', f'"{ROOT}/scenarios/')
    exec(compile(code, "README example", "exec"), {})
    assert (tmp_path / "custom.h5").exists()
