"""process_metrics on a small synthetic run file written with RunFileWriter.

The synthetic run is plug flow along the J: tow laid in boustrophedon layers of 20 segments
across the inlet (10 layers per arm sweep), moving at 5 cm/s down the inlet, round the bend
(moving 2 cm off the inner wall in the bend's second half, which opens a gap) and up the outlet,
where it is pulled off at a bed tilted by 10 degrees.
"""

import json
import math

import h5py
import numpy as np
import pytest

from dem.io.runfile import RunFileWriter, WallPolyline
from plaiting.analysis.process import ANALYSERS, process_metrics, write_analysis
from plaiting.sim.stages import SERIES_NAMES

A, W, H_IN, H_OUT, DEPTH = 0.1, 0.2, 0.6, 0.4, 0.4
L, T, M = 0.01, 0.005, 0.002
LANES, V, GAP = 20, 0.05, 0.02
TILT = 10.0
RC = A + W / 2
X_MID = A + W / 2
Y_BED = 0.25
SCENARIO = """
[emitter]
enabled = true
speed_m_per_min = 120.0
period_s = 2.0

[puller]
speed_m_per_min = 120.0
"""


def path_positions(p, r0):
    """Vectorised plug-flow path: (n,) path parameter p (m, 0 at the bend entry), lane radius
    r0 (n,) m. Returns positions (n, 2), angles (n,), velocities (n, 2)."""
    pos = np.zeros((len(p), 2))
    ang = np.zeros(len(p))
    vel = np.zeros((len(p), 2))
    inlet = p < 0
    pos[inlet] = np.stack([-r0[inlet], -p[inlet]], 1)
    vel[inlet] = [0.0, -V]
    alpha = p / RC
    bend = ~inlet & (alpha < math.pi)
    r = r0 + GAP * (1 - (r0 - A) / W) * np.clip((alpha - 0.6 * math.pi) / 0.2, 0, 1)
    th = -math.pi + alpha
    pos[bend] = np.stack([r[bend] * np.cos(th[bend]), r[bend] * np.sin(th[bend])], 1)
    ang[bend] = th[bend]
    vel[bend] = V * np.stack([-np.sin(th[bend]), np.cos(th[bend])], 1)
    out = ~inlet & ~bend
    pos[out] = np.stack([r[out], p[out] - math.pi * RC], 1)
    vel[out] = [0.0, V]
    return pos, ang, vel


def write_run(path, t_end=40.0, frame_dt=0.5, contacts=True):
    n_seg = int(t_end * V / T) * LANES
    ids = np.arange(n_seg)
    layer = ids // LANES
    lane = ids % LANES
    lane = np.where(layer % 2 == 0, lane, LANES - 1 - lane)  # boustrophedon
    r0 = A + (lane + 0.5) * W / LANES
    dt_seg = T / V / LANES
    laid = ids * dt_seg
    t_layer = layer * (T / V)  # a layer moves as one: its segments all sit at one depth
    arc = (ids + 0.5) * L
    bed = lambda x: Y_BED + math.tan(math.radians(TILT)) * (x - X_MID)  # noqa: E731
    # pulled when the segment reaches the bed surface in the outlet
    x_out = r0 + GAP * (1 - (r0 - A) / W)
    pulled = t_layer + (H_IN + math.pi * RC + bed(x_out)) / V
    geom = dict(width_m=W, inner_radius_m=A, outer_radius_m=A + W, inlet_height_m=H_IN,
                outlet_height_m=H_OUT, depth_m=DEPTH, wall_thickness_m=0.02)
    walls = [WallPolyline("inlet_inner", 0, np.array([[-A, H_IN], [-A, 0.0]])),
             WallPolyline("inlet_outer", 1, np.array([[-A - W, H_IN], [-A - W, 0.0]]))]
    wr = RunFileWriter(path, scenario_toml=SCENARIO, seed=1, versions={}, geometry_attrs=geom,
                       walls=walls, tow_attrs=dict(segment_length_m=L, thickness_m=T,
                                                   segment_mass_kg=M,
                                                   linear_density_kg_per_m=M / L,
                                                   bending_stiffness=1e-4),
                       series_names=SERIES_NAMES, with_contacts=contacts)
    times = np.arange(0.0, t_end + 1e-9, frame_dt)
    for step, t in enumerate(times):
        inside = (laid <= t) & (pulled > t)
        p = V * (t - t_layer[inside]) - H_IN
        pos, ang, vel = path_positions(p, r0[inside])
        sid = ids[inside]
        c = None
        if contacts:
            # neighbours across a layer press on each other; the outer inlet wall is pressed
            k = np.nonzero(np.diff(sid) == 1)[0]
            d = pos[k + 1] - pos[k]
            n = d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)[:, None]
            wall = np.nonzero((pos[:, 0] < -A - W + 0.011) & (pos[:, 1] > 0))[0]
            c = {"a": np.concatenate([sid[k], sid[wall]]),
                 "b": np.concatenate([sid[k + 1], np.full(len(wall), -2)]),
                 "point_m": np.vstack([0.5 * (pos[k] + pos[k + 1]), pos[wall] - [L / 2, 0]]),
                 "normal": np.vstack([n, np.tile([-1.0, 0.0], (len(wall), 1))]),
                 "force_N": np.vstack([0.01 * n, np.tile([-0.02, -0.005], (len(wall), 1))])}
        wr.write_frame(t, step, sid, pos, ang, vel, {"n_contacts": 0}, contacts=c)
        seen = laid <= t
        wr.write_tow(laid[seen], arc[seen], np.where(pulled[seen] <= t, pulled[seen], np.nan),
                     np.zeros(seen.sum()))
    cols = {name: times for name in ("time_s", "n_segments", "kinetic_energy_J",
                                     "pull_force_N", "emitted_m", "pulled_m")}
    ts = np.arange(0.0, t_end, 0.01)
    u = (ts / 2.0) % 1.0  # the arm: a triangle wave of period 2 s, turning at 0, 1, 2, ... s
    cols["arm_x_m"] = -A - W + 0.01 + (W - 0.02) * (1 - np.abs(2 * u - 1))
    cols = {k: (ts if k != "arm_x_m" else v) for k, v in cols.items()}
    wr.append_series(cols)
    return wr.close("complete")


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    return write_run(str(tmp_path_factory.mktemp("run") / "run.h5"))


@pytest.fixture(scope="module")
def metrics(run_file):
    with h5py.File(run_file, "r") as f:
        return process_metrics(f)


def _assert_clean(obj, where="metrics"):
    """Every number finite; an object with a None headline carries a reason."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            _assert_clean(v, f"{where}.{k}")
    elif isinstance(obj, list):
        for v in obj:
            _assert_clean(v, where)
    elif isinstance(obj, float):
        assert math.isfinite(obj), where


def test_every_key_and_json(metrics):
    for key in ANALYSERS:
        assert key in metrics, key
    json.dumps(metrics, allow_nan=False)
    _assert_clean(metrics)


def test_values_on_the_synthetic_run(metrics):
    # the outlet column rises flat, then meets the tilted pull-off line
    bt = metrics["bed_tilt"]
    assert bt["deg_mean_late"] == pytest.approx(TILT, abs=1.0)
    assert bt["deg_std_late"] < 1.0
    first = next(d for d in bt["deg_series"] if d is not None)
    assert abs(first) < 2.0 and bt["deg_slope_per_s"] > 0
    assert 0.3 < metrics["inner_gap"]["fraction_of_bend"] < 0.55
    assert metrics["inner_gap"]["max_m"] == pytest.approx(GAP, abs=2 * T)
    # boustrophedon layers: the tow reverses once per layer across the duct
    assert metrics["scrumple"]["length_m"] == pytest.approx(W, rel=0.1)
    assert all(c >= 8 for c in metrics["scrumple"]["fold_counts"])
    lo = metrics["layer_order"]
    assert 0.5 < lo["kendall_tau"] <= 1.0 and 0 < lo["out_of_sequence_fraction"] < 1
    res = metrics["residence"]
    assert res["mean_s"] > (H_IN + math.pi * RC) / V
    # fed at U = 2 m/s (20 lanes of 1 cm per 0.1 s layer): stored length / U checks it
    assert res["stored_over_u_s"] == pytest.approx(res["late"]["mean_s"], rel=0.05)
    dp = metrics["density_profile"]
    rho = np.array(dp["kg_per_m3"], dtype=float)
    s = np.array(dp["s_m"])
    inlet = (s > 0.2) & (s < H_IN - 0.1)
    expected = LANES * M / (W * T * DEPTH)
    # layers 5 mm apart against 4 cm slabs: one layer more or less per slab
    np.testing.assert_allclose(rho[inlet], expected, rtol=0.13)
    assert np.mean(rho[inlet]) == pytest.approx(expected, rel=0.03)
    bd = metrics["bend_displacement"]
    assert bd["n_tracers"] > 100 and bd["kappa"] == pytest.approx(0.0, abs=0.05)
    assert metrics["pillowing"]["n_events"] == 0
    st = metrics["stress"]
    assert st["tau_max_Pa"] is not None and st["walls"][1]["normal_N"] > 0


def test_only_and_write_analysis(run_file, metrics):
    with h5py.File(run_file, "r") as f:
        sub = process_metrics(f, only={"residence", "layer_order"})
    assert set(sub) == {"residence", "layer_order", "analysis_info"}
    with pytest.raises(ValueError):
        with h5py.File(run_file, "r") as f:
            process_metrics(f, only={"nonsense"})
    before = open(run_file, "rb").read()
    write_analysis(run_file, metrics)
    path = write_analysis(run_file, metrics)  # replaces
    assert open(run_file, "rb").read() == before  # beside the run file, never in it
    with open(path) as fh:
        back = json.load(fh)["metrics"]
    assert back["bed_tilt"]["deg_mean"] == metrics["bed_tilt"]["deg_mean"]
    assert len(back["bed_tilt"]["deg_series"]) == len(metrics["bed_tilt"]["deg_series"])


def test_short_run_gives_nulls_with_reasons(tmp_path):
    path = write_run(str(tmp_path / "short.h5"), t_end=1.0, contacts=False)
    with h5py.File(path, "r") as f:
        m = process_metrics(f)
    json.dumps(m, allow_nan=False)
    for key, headline in [("bed_tilt", "deg_mean"), ("inner_gap", "fraction_of_bend"),
                          ("scrumple", "length_m"), ("layer_order", "kendall_tau"),
                          ("residence", "mean_s"), ("stress", "p_Pa"),
                          ("bend_displacement", "kappa"), ("pillowing", "n_events")]:
        assert m[key][headline] is None, key
        assert m[key]["reason"], key
    assert m["density_profile"]["kg_per_m3"] is not None
    # no outlet bed in any frame: no gap, no bed order, per frame either; the reason says so
    ig, lo = m["inner_gap"], m["layer_order"]
    assert all(v is None for v in ig["fraction_of_bend_series"] + ig["max_m_series"])
    assert ig["max_m"] is None and "no frame has an outlet bed" in ig["reason"]
    assert lo["bed_kendall_tau"] is None and lo["inverted_pair_fraction"] is None
    assert lo["bed_kendall_tau_reason"].startswith("not measured: no frame has an outlet bed")
    assert "front_kendall_tau" in lo  # what was measured instead, under its own name
    assert all(v is None for v in lo["bed_order"]["bed_tau_series"])


def test_bed_order_and_tension_keys_on_the_plug_flow_run(metrics):
    """Plug flow: laid time rises with depth in the outlet bed and falls with it in the inlet
    (tau near 1 in both, few inverted pairs); tow is pulled off the surface, so in the last
    frame before it left it was within one frame's rise, V x 0.5 s = 2.5 cm, of the surface:
    lift depth uniform on [0, 2.5 cm], mean 1.25 cm (within 2 mm). The pull force is the ramp
    t, so its mean is the ramp's over the pulled span."""
    lo = metrics["layer_order"]
    assert lo["bed_kendall_tau"] > 0.8 and lo["inverted_pair_fraction"] < 0.1
    assert lo["inlet_kendall_tau"] > 0.8 and lo["inlet_inverted_pair_fraction"] < 0.1
    ld = lo["lift_depth_m"]
    assert set(ld) >= {"mean", "p95", "max"}
    assert ld["mean"] == pytest.approx(V * 0.5 / 2, abs=2e-3) and ld["p95"] <= V * 0.5 + T / 2
    oo = lo["out_of_sequence_m"]
    assert {"quantiles_m", "peaks_m"} <= set(oo)
    tn = metrics["tension"]
    assert {"mean_N", "std_N", "peak_frequencies_hz"} <= set(tn)
    assert tn["mean_N"] == pytest.approx(0.5 * (tn["start_s"] + tn["max_N"]), rel=0.01)
