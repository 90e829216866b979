"""The compressible web (dem.web): its law, its set, the engine's capsules, the run file."""

from __future__ import annotations

import math

import h5py
import numpy as np
import pytest
from conftest import SMALL, write_fake_run

from dem.chain import ChainDef
from dem.io.runfile import frame_thickness, read_frame
from dem.web import WebLaw, WebState, contact_overlap_fractions, segment_pressure_Pa
from dem.world import SolverDef, World

L, C = 0.01, 0.3  # segment length, web width (m)
LAW = WebLaw(loose_thickness_m=0.005, min_thickness_m=0.001, p0_Pa=300.0, set_kept=0.8,
             depth_m=C, smoothing_s=0.0, interval_s=0.004)
WEB_SET = ['tow.web="compressible"', "tow.web_min_thickness_m=0.0015", "tow.web_p0_Pa=20.0",
           "tow.web_set_kept=0.8", "run.sim_time_s=1.5",
           "solver.substeps=2"]  # the thinnest web's tunnelling limit


def _stack_contacts(p_Pa: float, n: int) -> dict:
    """A flat stack of n segments on a wall (id -1) under pressure p: each contact carries
    p l c along its normal (from a to b, upward)."""
    f = p_Pa * L * C
    a = np.array([-1, *range(n - 1)])
    b = np.arange(n)
    normal = np.tile([0.0, 1.0], (n, 1))
    return {"a": a, "b": b, "normal": normal, "force_N": normal * f}


def test_law_is_van_wyk_between_the_loose_web_and_the_floor():
    p = np.array([0.0, 300.0, 2100.0, 1e9, -5.0])
    t = LAW.equilibrium_thickness(p)
    assert t[0] == t[4] == 0.005
    assert t[1] == pytest.approx(0.005 / 2 ** (1 / 3), rel=1e-12)
    assert t[2] == pytest.approx(0.0025, rel=1e-12)  # (1 + 7)^(1/3) = 2
    assert t[3] == 0.001  # the floor
    # van Wyk: p = K (phi^3 - phi0^3) with phi = phi0 t0 / t, K phi0^3 = p0
    q = np.geomspace(1.0, 3e4, 20)
    phi_rel = 0.005 / LAW.equilibrium_thickness(q)
    assert np.allclose(300.0 * (phi_rel**3 - 1.0), q, rtol=1e-10)
    assert np.allclose(LAW.pressure_for(LAW.equilibrium_thickness(q)), q, rtol=1e-10)


def test_bad_law_parameters_are_refused():
    with pytest.raises(ValueError, match="min_thickness"):
        WebLaw(0.005, 0.006, 300.0, 0.8, C, 0.0, 0.004)
    with pytest.raises(ValueError, match="set_kept"):
        WebLaw(0.005, 0.001, 300.0, 1.5, C, 0.0, 0.004)


def test_a_flat_stack_reads_the_pressure_on_it():
    p = segment_pressure_Pa(4, **{k: v for k, v in _stack_contacts(500.0, 4).items()},
                            segment_length_m=L, depth_m=C)
    # every layer but the top one is pushed from both faces; the top one from below only
    assert np.allclose(p, [500.0, 500.0, 500.0, 250.0], rtol=1e-12)


def test_compression_follows_the_load_and_the_set_is_kept_on_unloading():
    w = WebState(LAW, L)
    moved, t = w.update(4, _stack_contacts(2100.0, 4))
    assert list(moved) == [0, 1, 2, 3]
    assert np.allclose(w.thickness_m[:3], 0.0025, rtol=1e-12)
    none = {k: v[:0] for k, v in _stack_contacts(0.0, 1).items()}
    w.update(4, none)  # load off
    # t = t_c + (1 - kept) (t0 - t_c): 80 % of the strain kept
    assert np.allclose(w.thickness_m[:3], 0.0025 + 0.2 * 0.0025, rtol=1e-12)
    w.update(4, _stack_contacts(300.0, 4))  # reloading below the set: no further thinning
    t_eq = 0.005 / 2 ** (1 / 3)
    assert np.allclose(w.thickness_m[:3], 0.0025 + 0.2 * (t_eq - 0.0025), rtol=1e-12)
    elastic = WebState(WebLaw(0.005, 0.001, 300.0, 0.0, C, 0.0, 0.004), L)
    elastic.update(4, _stack_contacts(2100.0, 4))
    elastic.update(4, none)
    assert np.all(elastic.thickness_m == 0.005)


def test_load_is_smoothed_over_the_stated_time():
    law = WebLaw(0.005, 0.001, 300.0, 0.0, C, smoothing_s=0.02, interval_s=0.004)
    w = WebState(law, L)
    w.update(2, _stack_contacts(1000.0, 2))
    assert w.pressure_Pa[0] == pytest.approx(1000.0 * (1 - math.exp(-0.2)), rel=1e-12)
    assert law.gain == pytest.approx(1 - math.exp(-0.2), rel=1e-12)


def _world_with(n: int) -> tuple[World, ChainDef]:
    chain = ChainDef(segment_length_m=L, radius_m=0.0025, linear_density_kg_per_m=0.33,
                     bending_stiffness_N_m2=5e-5, bending_damping_ratio=0.5, friction=0.5)
    w = World(SolverDef(dt_s=1e-3), gravity_m_per_s2=(0.0, 0.0))
    w.set_chain(chain)
    for i in range(n):
        w.add_segment(i, (0.1 * i, 0.0), 0.0, (0.0, 0.0))
    return w, chain


def test_thinning_keeps_mass_and_moment():
    w, chain = _world_with(2)
    w.set_radii(np.array([0]), np.array([0.0006]))
    assert w.radii(np.array([0, 1])).tolist() == [0.0006, 0.0025]
    # a push of F for one step gives dv = F dt / m, a torque F r at the end dw = F r dt / I
    f, dt = 1e-3, 1e-3
    for i in (0, 1):
        w.apply_force(i, (0.0, f), tuple(w.segment_local_to_world(i, (0.5 * L, 0.0))))
    w.step()
    s = w.snapshot()
    m, moment = chain.segment_mass_kg, chain.segment_moment_kg_m2
    assert s["velocity_m_per_s"][:, 1] == pytest.approx([f * dt / m] * 2, rel=1e-9)
    assert s["angular_velocity"] == pytest.approx([f * 0.5 * L * dt / moment] * 2, rel=1e-9)


def test_overlap_is_judged_against_the_thickness_now():
    thick = {0: 0.004, 1: 0.002, 2: 0.001}

    def of(ids):
        return np.array([thick[int(i)] for i in ids])

    frac = contact_overlap_fractions(np.array([0.0006, 0.0003, 0.0005]), np.array([0, 1, -1]),
                                     np.array([1, 2, 2]), of)
    assert frac == pytest.approx([0.0006 / 0.003, 0.0003 / 0.0015, 0.5], rel=1e-12)


@pytest.fixture(scope="module")
def web_run(tmp_path_factory):
    import plaiting

    d = tmp_path_factory.mktemp("web")
    scn = d / "small.toml"
    scn.write_text(SMALL)
    out = d / "web.h5"
    plaiting.run(str(scn), out=str(out), set=WEB_SET)
    return scn, out


def test_run_records_thickness_per_segment_per_frame(web_run):
    import plaiting

    scn, out = web_run
    data = plaiting.load_run(out)
    assert data.status == "complete"
    t = data.thickness_m
    assert t.shape == data.seg_id.shape
    assert np.all((t >= 0.0015 * (1 - 1e-6)) & (t <= 0.004 * (1 + 1e-6)))
    assert np.min(t) < 0.0039  # the landed tow took load and thinned
    last = data.frame(-1)
    with h5py.File(out) as f:
        assert np.allclose(read_frame(f, data.n_frames - 1)["thickness_m"], last.thickness_m)
        m = f["tow"].attrs["segment_mass_kg"]
        assert f["tow"].attrs["web"] == "compressible"
    assert m == pytest.approx(0.33 * 0.01, rel=1e-12)  # mass per length unchanged


def test_runs_with_the_web_are_deterministic(web_run, tmp_path):
    import plaiting

    scn, out = web_run
    again = tmp_path / "again.h5"
    plaiting.run(str(scn), out=str(again), set=WEB_SET)
    a, b = plaiting.load_run(out), plaiting.load_run(again)
    assert np.array_equal(a.thickness_m, b.thickness_m)
    assert np.array_equal(a.position_m, b.position_m)


def test_rigid_run_files_read_with_the_constant_thickness(tmp_path):
    import plaiting

    path = write_fake_run(str(tmp_path / "old.h5"))
    data = plaiting.load_run(path)
    with h5py.File(path) as f:
        t0 = float(f["tow"].attrs["thickness_m"])
        assert "thickness_m" not in f["frames"]
        assert np.all(frame_thickness(f, 0) == t0)
    assert np.all(data.thickness_m == np.float32(t0)) and data.frame(0).thickness_m.size


def test_web_state_survives_a_checkpoint(web_run):
    # a checkpoint is the pickled scene: the web's state and the engine's radii come back
    # whole, and the engine has what the web last gave it
    import pickle

    import plaiting

    scn, _ = web_run
    sim = plaiting.Simulation(str(scn), set=WEB_SET)
    sim.run(1.0)
    scene = sim.scene
    back = pickle.loads(pickle.dumps(scene))
    ids = np.array(scene.world.segment_ids())
    for name in ("thickness_m", "pressure_Pa", "set_m", "pushed_m"):
        assert np.array_equal(getattr(back.web, name), getattr(scene.web, name)), name
    radii = scene.world.radii(ids)
    assert np.array_equal(back.world.radii(ids), radii)
    assert np.array_equal(radii, 0.5 * scene.web.thickness_of(ids))
    assert radii.min() < 0.5 * 0.004  # some took load
    assert np.array_equal(sim.arrays()["thickness_m"], 2 * radii)
    sim.close()


@pytest.mark.parametrize("sets, field", [
    (['tow.web="compressible"', "tow.web_min_thickness_m=0.001"], "tow.web_p0_Pa"),
    (['tow.web="compressible"', "tow.web_p0_Pa=100.0"], "tow.web_min_thickness_m"),
    (['tow.web="compressible"', "tow.web_p0_Pa=100.0", "tow.web_min_thickness_m=0.005"],
     "tow.web_min_thickness_m"),
    (['tow.web="compressible"', "tow.web_p0_Pa=100.0", "tow.web_min_thickness_m=0.001",
      "tow.web_update_interval_s=0.0001"], "tow.web_update_interval_s"),
    (["tow.web_set_kept=1.5"], "tow.web_set_kept"),
])
def test_bad_web_keys_are_one_line_errors(tmp_path, sets, field):
    from plaiting.errors import InputError
    from plaiting.scenario import load

    p = tmp_path / "s.toml"
    p.write_text(SMALL)
    with pytest.raises(InputError) as exc:
        load(str(p), sets)
    line = exc.value.line()
    assert field in line and "\n" not in line, line
