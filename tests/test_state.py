"""Packed states (plaiting.sim.state): a run kept its checkpoints as states; a run started from
one continues bit for bit with the same seed, forks with another, and a state made for
another box or tow is refused with one line."""

from __future__ import annotations

import subprocess
import sys
import tomllib

import h5py
import numpy as np
import pytest
import tomli_w
from conftest import SMALL_LEVEL, write_scenario

from dem.io.runfile import read_frame
from plaiting.errors import InputError
from plaiting.sim import state
from plaiting.sim.run_loop import execute, load_model

LEVEL = SMALL_LEVEL


def _with_run(text: str, **run) -> str:
    raw = tomllib.loads(text)
    raw["run"].update(run)
    return tomli_w.dumps(raw)


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    """2 s of the small box, states kept at 0.5, 1.0, 1.5 s."""
    d = tmp_path_factory.mktemp("orig")
    scn = write_scenario(d, _with_run(LEVEL, checkpoint_interval_s=0.5, keep_states=True))
    out = str(d / "a.h5")
    execute(load_model(scn), out)
    return d, scn, out


def _frames(path):
    """{time: (seg_id, position, angle, velocity)} of every frame of a run file."""
    out = {}
    with h5py.File(path, "r") as f:
        for i in range(len(f["frames/time_s"])):
            fr = read_frame(f, i)
            out[round(fr["time_s"], 6)] = tuple(
                fr[k] for k in ("seg_id", "position_m", "angle_rad", "velocity_m_per_s"))
    return out


def test_a_run_keeps_its_checkpoints_as_states(original):
    _, _, out = original
    kept = state.kept_states(out)
    assert list(kept) == pytest.approx([0.5, 1.0, 1.5])
    head, _ = state.read_header(kept[1.0])
    assert head["time_s"] == pytest.approx(1.0) and head["segments"] > 0
    assert head["jbox"]["width_m"] == 0.15 and head["tow"]["friction"] == 0.5


def test_a_run_from_a_state_continues_bit_for_bit(original, tmp_path):
    d, _, out = original
    src = state.kept_states(out)[1.0]
    scn = write_scenario(tmp_path, _with_run(LEVEL, checkpoint_interval_s=0.5,
                                             start_state=src, sim_time_s=1.0))
    fork = str(tmp_path / "b.h5")
    res = execute(load_model(scn), fork)
    assert res.status == "complete" and res.sim_time_s == pytest.approx(2.0)
    a, b = _frames(out), _frames(fork)
    assert sorted(b) == pytest.approx([1.25, 1.5, 1.75, 2.0], abs=1e-3)
    for t in b:
        for x, y in zip(a[t], b[t], strict=True):
            assert np.array_equal(x, y), f"frame at {t} s differs"
    with h5py.File(out) as fa, h5py.File(fork) as fb:
        for k in ("pull_force_N", "pulled_m", "n_segments"):
            na = fa["series"][k][:]
            nb = fb["series"][k][:]
            assert np.array_equal(na[-len(nb):], nb), k
        assert np.array_equal(fa["level_control/nip_speed_m_per_s"][-4:],
                              fb["level_control/nip_speed_m_per_s"][-4:])
        assert fb.attrs["start_time_s"] == pytest.approx(1.0)
        assert fb.attrs["start_state_sha256"] == state.file_sha256(src)


def test_a_forks_layer_order_counts_its_own_tow_apart(original, tmp_path):
    """A run from a state records its start time, and its layer order gives the pulled
    tow's figures again over the tow laid after it (own_tow); a run from empty does not."""
    from plaiting.metrics import analyse_run

    _, _, out = original
    src = state.kept_states(out)[1.0]
    scn = write_scenario(tmp_path, _with_run(LEVEL, start_state=src, sim_time_s=1.0))
    fork = str(tmp_path / "b.h5")
    execute(load_model(scn), fork)
    lo = analyse_run(fork, ["layer_order"])["layer_order"]
    own = lo["own_tow"]
    assert own["laid_from_s"] == pytest.approx(1.0)
    with h5py.File(fork) as f:
        laid, pulled = f["tow/laid_time_s"][:], f["tow/pulled_time_s"][:]
    assert own["lift_depth_m"]["n"] <= lo["lift_depth_m"]["n"]
    assert own["out_of_sequence_m"]["n"] <= int(np.sum(np.isfinite(pulled) & (laid >= 1.0)))
    assert "own_tow" not in analyse_run(out, ["layer_order"])["layer_order"]


def test_another_seed_forks(original, tmp_path):
    _, _, out = original
    src = state.kept_states(out)[1.0]
    scn = write_scenario(tmp_path, _with_run(LEVEL, checkpoint_interval_s=0.5, seed=2,
                                             start_state=src, sim_time_s=1.0))
    fork = str(tmp_path / "c.h5")
    execute(load_model(scn), fork)
    a, c = _frames(out), _frames(fork)
    # the first frame after the state is the state's tow moved on: the same segments
    assert np.array_equal(a[1.2496][0], c[1.2496][0])
    assert not np.array_equal(a[2.0][1], c[2.0][1])
    # the seed perturbs only the feed's jitter: laid history is the state's
    with h5py.File(out) as fa, h5py.File(fork) as fc:
        la, lc = fa["tow/laid_time_s"][:], fc["tow/laid_time_s"][:]
        n = int(np.sum(la <= 1.0))
        assert np.array_equal(la[:n], lc[:n])


def test_a_state_of_another_box_or_tow_is_refused(original, tmp_path):
    _, _, out = original
    src = state.kept_states(out)[1.0]
    wide = LEVEL.replace("width_m = 0.15", "width_m = 0.2")
    scn = write_scenario(tmp_path, _with_run(wide, start_state=src))
    with pytest.raises(InputError, match=r"another jbox \(jbox.width_m = 0.15 in the state"):
        load_model(scn)
    soft = LEVEL.replace("friction = 0.5", "friction = 0.4")
    scn = write_scenario(tmp_path, _with_run(soft, start_state=src), "t.toml")
    with pytest.raises(InputError, match="another tow"):
        load_model(scn)


def _with_web(text: str, **tow) -> str:
    raw = tomllib.loads(text)
    raw["tow"].update({"web": "compressible", "web_min_thickness_m": 0.003,
                       "web_p0_Pa": 20.0, **tow})
    return tomli_w.dumps(raw)


def _fork_of_1s(original, tmp_path, with_tow, name: str) -> str:
    """A 1 s run from the original's state at 1.0 s, its [tow] changed by ``with_tow``
    (states kept every 0.5 s); returns the run file."""
    _, _, out = original
    src = state.kept_states(out)[1.0]
    scn = write_scenario(tmp_path, with_tow(_with_run(
        LEVEL, checkpoint_interval_s=0.5, keep_states=True, start_state=src,
        sim_time_s=1.0)), name + ".toml")
    run = str(tmp_path / (name + ".h5"))
    execute(load_model(scn), run)
    return run


def test_a_rigid_state_forks_into_a_compressible_web(original, tmp_path):
    """The web's law is the one part of [tow] a fork may change: the state's capsules start
    as the loose web and thin under their load; the thinned state then refuses a rigid tow."""
    web = _fork_of_1s(original, tmp_path, _with_web, "w")
    with h5py.File(web) as f:
        i0, n = f["frames/start"][-1], f["frames/count"][-1]
        t = f["frames/thickness_m"][i0:i0 + n]  # the last frame's segments
        assert f["tow"].attrs["web"] == "compressible"
    # the loose web is the state's 4 mm; the loaded tow thins, never below the floor
    assert t.max() <= 0.004 + 1e-12 and t.min() >= 0.003 - 1e-12
    assert np.mean(t < 0.0039) > 0.2, np.mean(t < 0.0039)
    # a state of the thinned web cannot go on as rigid capsules: one line, naming the key
    thin = state.kept_states(web)[1.5]
    scn = write_scenario(tmp_path, _with_run(LEVEL, start_state=thin), "r.toml")
    with pytest.raises(InputError, match="web is compressible.*this tow is rigid"):
        load_model(scn)
    # another law on the thinned web goes on (its thicknesses and sets are kept)
    scn = write_scenario(tmp_path, _with_web(_with_run(LEVEL, start_state=thin),
                                             web_p0_Pa=40.0), "c.toml")
    load_model(scn)


def _with_plastic(text: str, **tow) -> str:
    raw = tomllib.loads(text)
    raw["tow"].update({"model": "plastic", "bend_yield_torque_N_m": 1e-6, **tow})
    return tomli_w.dumps(raw)


def test_an_elastic_state_forks_into_a_plastic_tow(original, tmp_path):
    """The plastic set may be switched on at a fork: the state's hinges start unyielded at
    their crimp and take a set where loaded past yield; the plastic state then refuses an
    elastic tow, and goes on under other yields."""
    with h5py.File(original[2]) as f:
        rest0 = f["tow/rest_angle_rad"][:]  # the elastic run: every hinge at its crimp
    pl = _fork_of_1s(original, tmp_path, _with_plastic, "p")
    with h5py.File(pl) as f:
        rest = f["tow/rest_angle_rad"][:]
        assert f.attrs["start_time_s"] == pytest.approx(1.0)
    n = min(len(rest0), len(rest))
    moved = np.abs(rest[1:n] - rest0[1:n]) > 1e-6  # joint 0 has no hinge
    assert moved.mean() > 0.1, moved.mean()  # loaded past a tiny yield: a set is taken
    plastic_state = state.kept_states(pl)[1.5]
    scn = write_scenario(tmp_path, _with_run(LEVEL, start_state=plastic_state), "e.toml")
    with pytest.raises(InputError, match="tow is plastic.*this tow is elastic"):
        load_model(scn)
    scn = write_scenario(tmp_path, _with_plastic(_with_run(LEVEL, start_state=plastic_state),
                                                 bend_yield_torque_N_m=1e-3), "q.toml")
    load_model(scn)


def test_cli_refuses_a_foreign_state_with_one_line_and_touches_no_output(original, tmp_path):
    _, _, out = original
    src = state.kept_states(out)[1.0]
    wide = LEVEL.replace("width_m = 0.15", "width_m = 0.2")
    scn = write_scenario(tmp_path, _with_run(wide, start_state=src))
    run_out = tmp_path / "x.h5"
    r = subprocess.run([sys.executable, "-m", "plaiting.cli", "run", str(scn), "-o",
                        str(run_out)], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("error: the start state")
    assert not list(tmp_path.glob("x.h5*"))


def test_damaged_or_missing_state_is_one_line(original, tmp_path):
    _, _, out = original
    bad = tmp_path / "bad.jbxstate"
    data = open(state.kept_states(out)[1.0], "rb").read()
    bad.write_bytes(data[:-100])
    scn = write_scenario(tmp_path, _with_run(LEVEL, start_state=str(bad)))
    with pytest.raises(InputError, match="truncated or damaged"):
        load_model(scn)
    scn = write_scenario(tmp_path, _with_run(LEVEL, start_state="no_such_state"), "u.toml")
    with pytest.raises(InputError, match="no shipped state named"):
        load_model(scn)


def test_jbox_state_writes_the_state_at_a_kept_time(original, tmp_path):
    _, _, out = original
    dst = tmp_path / "s.jbxstate"
    r = subprocess.run([sys.executable, "-m", "plaiting.cli", "state", out, "--at", "1.5",
                        "-o", str(dst)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    head, _ = state.read_header(str(dst))
    assert head["time_s"] == pytest.approx(1.5)
    r = subprocess.run([sys.executable, "-m", "plaiting.cli", "state", out, "--at", "0.7",
                        "-o", str(tmp_path / "t.jbxstate")], capture_output=True, text=True)
    assert r.returncode == 2 and "the run has states at t = 0.5, 1, 1.5 s" in r.stderr


def test_bench_scene_runs_a_state_and_reports_its_figures(original):
    from plaiting.bench.steady import bench_scene

    _, _, out = original
    r = bench_scene(state.kept_states(out)[1.5], sim_time_s=0.5, skip_s=0.0)
    assert r["status"] == "complete" and r["sim_time_s"] == pytest.approx(0.5)
    assert r["sim_s_per_wall_hour"] > 0 and 0 < r["engine_fraction"] < 1
    assert r["segments"]["start"] == state.read_header(state.kept_states(out)[1.5])[0][
        "segments"]
    assert set(r["stability"]) == {"max_joint_stretch", "overlap_p99_fraction",
                                   "max_overlap_fraction"}
    # an elastic, rigid tow: no web or plastic time; the contacts are read (the guards)
    parts = r["part_fractions"]
    assert parts["web_update"] == parts["web_push"] == parts["plastic"] == 0.0
    assert 0 < parts["contacts"] < 1 and not r["web"] and not r["plastic"]
    # the same state with its web made compressible: the web's parts are timed
    w = bench_scene(state.kept_states(out)[1.5], sim_time_s=0.5, skip_s=0.0, overrides=[
        'tow.web="compressible"', "tow.web_min_thickness_m=0.003", "tow.web_p0_Pa=20.0"])
    assert w["web"] and w["part_fractions"]["web_update"] > 0
    assert w["part_fractions"]["web_push"] > 0


def test_jbox_state_refuses_a_checkpoint_that_is_not_its_runs(original, tmp_path):
    """A checkpoint beside a run file is checked as `jbox resume` checks it (identity and the
    frames it was made after) before it is unpickled: another seed's is refused, one line,
    exit 2, no state written."""
    import shutil

    from conftest import kill_after_first_checkpoint

    d, _, out = original
    sib = write_scenario(tmp_path, _with_run(LEVEL, checkpoint_interval_s=0.5, seed=9))
    kill_after_first_checkpoint(tmp_path / "b.h5", sib)
    assert (tmp_path / "b.h5.ckpt").exists()
    shutil.copy(out, tmp_path / "c.h5")
    shutil.copy(tmp_path / "b.h5.ckpt", tmp_path / "c.h5.ckpt")
    dst = tmp_path / "s.jbxstate"
    r = subprocess.run([sys.executable, "-m", "plaiting.cli", "state", str(tmp_path / "c.h5"),
                        "-o", str(dst)], capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    assert "belongs to another run" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not dst.exists()


def test_forks_bench_takes_the_run_that_made_the_state(original, tmp_path):
    """`python -m plaiting.bench.forks A B --through T`: A is the run that kept the state B
    started from at T; a wrong T is refused."""
    from plaiting.bench.forks import fork_decorrelation

    _, _, out = original
    src = state.kept_states(out)[1.0]
    scn = write_scenario(tmp_path, _with_run(LEVEL, seed=7, start_state=src, sim_time_s=1.0))
    fork = str(tmp_path / "f.h5")
    execute(load_model(scn), fork)
    r = fork_decorrelation(out, fork, window_s=0.5, through_s=1.0)
    assert r["start_time_s"] == 1.0 and r["seeds"] == [1, 7]
    with pytest.raises(ValueError, match="did not start"):
        fork_decorrelation(out, fork, through_s=0.5)
    with pytest.raises(ValueError, match="same state"):
        fork_decorrelation(out, fork)
