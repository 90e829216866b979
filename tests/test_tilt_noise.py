"""Tilt above the noise: block-mean standard errors, beds built at a known tilt, and the mass
surface estimator measured on them."""

import math

import numpy as np
import pytest

from plaiting.analysis.bed_mass_tilt import LEVEL_BIAS_DEG, mass_tilt_frame, summarise_mass_tilt
from plaiting.analysis.bed_tilt import bed_tilt_frame, fit_line
from plaiting.analysis.common import TowShape
from plaiting.analysis.tilt_beds import (
    cut_bed,
    cut_is_inside,
    folded_stack,
    outlet_side,
    shear_bed,
)
from plaiting.analysis.tilt_noise import expected_move_deg, format_noise, noise_tests
from plaiting.analysis.tilt_stats import beyond_noise, block_mean_se, t975, tilt_stats
from plaiting.geometry import JBoxGeometry

# the scaled box of the level-held runs: w 0.15 m, a 0.06 m, outlet 0.45 m; 1 cm x 4 mm links
GEOM = JBoxGeometry(inner_radius_m=0.06, width_m=0.15, inlet_height_m=0.9, outlet_height_m=0.45,
                    depth_m=0.3)
TOW = TowShape(segment_length_m=0.01, thickness_m=0.004, segment_mass_kg=0.0033)


def test_block_se_of_a_step_series():
    # 1 s frames, 5 s blocks holding 0, 1, 2, 3: se = std([0..3]) / 2
    t = np.arange(20.0)
    v = np.repeat([0.0, 1.0, 2.0, 3.0], 5)
    b = block_mean_se(t, v, 5.0)
    assert b["n_blocks"] == 4
    assert b["block_means"] == pytest.approx([0.0, 1.0, 2.0, 3.0])
    assert b["se"] == pytest.approx(np.std([0, 1, 2, 3], ddof=1) / 2)
    assert b["ci_high"] - 1.5 == pytest.approx(t975(3) * b["se"])


def test_block_se_skips_unmeasured_frames_and_short_blocks():
    t = np.arange(12.0)
    v = np.array([1.0, np.nan, 1.0, 1.0, np.nan, 3.0, 3.0, 3.0, 3.0, 3.0, np.nan, np.nan])
    b = block_mean_se(t, v, 5.0)
    # the third block (t = 10, 11) has no measured frame
    assert b["n_blocks"] == 2 and b["block_means"] == pytest.approx([1.0, 3.0])
    assert block_mean_se([0.0], [1.0])["se"] is None


def test_block_se_matches_the_spread_of_means_of_a_correlated_series():
    # AR(1) at the steady bed's lag-1 correlation (0.57 per 0.5 s frame), 60 s per run: the
    # block SE must match the real scatter of the run means over many runs (within 20 %)
    rng = np.random.default_rng(3)
    n_runs, n, rho = 400, 120, 0.57
    x = np.zeros((n_runs, n))
    x[:, 0] = rng.normal(size=n_runs)
    for k in range(1, n):
        x[:, k] = rho * x[:, k - 1] + math.sqrt(1 - rho * rho) * rng.normal(size=n_runs)
    t = 0.5 * np.arange(n)
    se = np.array([block_mean_se(t, row, 5.0)["se"] for row in x])
    true_sd = x.mean(axis=1).std(ddof=1)
    assert math.sqrt(np.mean(se ** 2)) == pytest.approx(true_sd, rel=0.2)
    # and the naive se (frames independent) is too small by about sqrt((1 + rho) / (1 - rho))
    naive = x.std(axis=1, ddof=1).mean() / math.sqrt(n)
    assert naive < 0.7 * true_sd


def test_beyond_noise():
    assert beyond_noise(3.0, 1.0, 10) == 1.0  # 3 > t975(9) = 2.26
    assert beyond_noise(-3.0, 1.0, 10) == 1.0
    assert beyond_noise(3.0, 1.0, 10, level_bias_deg=1.0) == 0.0  # 2 < 2.26
    assert beyond_noise(3.0, 1.0, 10, level_bias_se_deg=1.0) == 0.0  # 3 < 2.26 sqrt(2)
    assert beyond_noise(3.0, None, 10) is None and beyond_noise(None, 1.0, 10) is None


def test_tilt_stats_carries_the_block_error():
    t = 0.5 * np.arange(40)
    deg = np.where(np.arange(40) % 2, -4.0, -8.0)  # mean -6, every block the same
    s = tilt_stats(t, deg)
    assert s["mean_deg"] == pytest.approx(-6.0)
    assert s["n_blocks"] == 4.0 and s["se_block_deg"] == pytest.approx(0.0)
    assert s["beyond_noise"] == 1.0
    assert s["mean_ci_low"] == pytest.approx(-6.0)
    # alternating frames: lag-1 correlation -1, and 2 s means (4 frames) all -6
    assert s["lag1"] == pytest.approx(-1.0, abs=0.03)
    assert s["block_std_2s_deg"] == pytest.approx(0.0)
    empty = tilt_stats(t, [None] * 40)
    assert empty["se_block_deg"] is None and empty["beyond_noise"] is None
    assert empty["lag1"] is None


# --- beds of known tilt --------------------------------------------------------------------

def _bed():
    """A folded stack 8 cm tall, level, and some tow off the outlet side (inlet and bend)."""
    p, a = folded_stack(GEOM, TOW, 0.0, 0.08, seed=1)
    extra = np.array([[-0.1, 0.3], [0.0, -0.15], [0.03, -0.05]])
    return np.vstack([p, extra]), np.concatenate([a, np.zeros(3)])


def test_shear_adds_its_slope_to_every_line_fit():
    p, a = _bed()
    q, b = shear_bed(p, a, GEOM, 10.0)
    m = outlet_side(p, GEOM)
    s = math.tan(math.radians(10.0))
    xm = GEOM.a + GEOM.width_m / 2
    np.testing.assert_allclose(q[m, 1] - p[m, 1], s * (p[m, 0] - xm))
    np.testing.assert_array_equal(q[~m], p[~m])
    np.testing.assert_array_equal(b[~m], a[~m])
    # a horizontal segment becomes one along the slope
    flat = m & (np.abs(a) < 1e-9)
    if flat.any():
        assert b[flat] == pytest.approx(math.atan(s))
    k0, _, _ = fit_line(p[m, 0], p[m, 1])
    k1, _, _ = fit_line(q[m, 0], q[m, 1])
    assert k1 - k0 == pytest.approx(s, abs=1e-9)


def test_cut_bed_removes_tow_above_the_plane():
    p, a = _bed()
    q, _ = cut_bed(p, a, GEOM, -8.0, 0.04, lift_m=0.01)
    m = outlet_side(q, GEOM)
    xm = GEOM.a + GEOM.width_m / 2
    plane = 0.04 + math.tan(math.radians(-8.0)) * (q[m, 0] - xm)
    assert np.all(q[m, 1] <= plane + 1e-12)
    assert np.count_nonzero(~m) == 3  # the tow off the outlet side is kept, unlifted


def test_cut_is_inside():
    x = np.array([0.07, 0.13, 0.2])
    assert cut_is_inside(x, [0.08, 0.08, 0.08], GEOM, 0.0, 0.05, 0.02)
    assert not cut_is_inside(x, [0.08, 0.06, 0.08], GEOM, 0.0, 0.05, 0.02)
    assert not cut_is_inside(x, [0.08, np.nan, 0.08], GEOM, 0.0, 0.05, 0.02)


def test_folded_stack_is_rough_and_in_the_duct():
    p, a = folded_stack(GEOM, TOW, 10.0, 0.06, fold_m=0.025, seed=2)
    assert np.all((p[:, 0] > GEOM.a) & (p[:, 0] < GEOM.b))
    # consecutive segments are joined: their centres at most one segment length apart
    # (less where a chord cuts a fold's corner), except between passes
    gaps = np.hypot(*np.diff(p, axis=0).T)
    assert np.mean(gaps <= TOW.segment_length_m + 1e-9) > 0.9
    assert np.median(gaps) > 0.6 * TOW.segment_length_m
    # the top of the stack lies along the tilt, roughly: a line fit to the highest segment
    # per 1.5 cm of x has the stack's slope within 3 degrees
    edges = np.linspace(GEOM.a, GEOM.b, 11)
    xs, ys = [], []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        m = (p[:, 0] >= lo) & (p[:, 0] < hi)
        if m.any():
            xs.append(p[m, 0][np.argmax(p[m, 1])])
            ys.append(p[m, 1].max())
    k, _, _ = fit_line(np.array(xs), np.array(ys))
    assert math.degrees(math.atan(k)) == pytest.approx(10.0, abs=3.0)


@pytest.mark.parametrize("deg", [-15.0, 0.0, 15.0])
def test_grid_estimator_on_folded_stacks(deg):
    # the per-frame estimator of bed_tilt.py on ten rough stacks of one tilt: its bias and
    # spread there (docs/tilt_estimator.md: up to 3.3 and 2.6 degrees)
    d = np.array([bed_tilt_frame(*folded_stack(GEOM, TOW, deg, 0.06, seed=s), GEOM, TOW)["deg"]
                  for s in range(10)])
    assert np.all(np.isfinite(d))
    assert abs(d.mean() - deg) < 4.0
    assert d.std(ddof=1) < 3.5


# --- the mass surface ----------------------------------------------------------------------

@pytest.mark.parametrize("deg,tol_mass,tol_domed", [(-15.0, 2.0, 3.5), (-5.0, 1.5, 1.5),
                                                    (0.0, 1.0, 1.0), (5.0, 1.5, 1.5),
                                                    (15.0, 2.0, 3.5)])
def test_mass_surface_on_folded_stacks(deg, tol_mass, tol_domed):
    # ten rough stacks of one tilt: measured (docs/tilt_estimator.md) mass bias <= 1.3 deg,
    # spread <= 1.2; the dome fit reads about 85 % of a 15 degree tilt (bias 2.2-2.5)
    r = [mass_tilt_frame(*folded_stack(GEOM, TOW, deg, 0.06, seed=s), GEOM, TOW)
         for s in range(10)]
    m = np.array([x["deg"] for x in r])
    d = np.array([x["deg_domed"] for x in r])
    assert np.all(np.isfinite(m)) and np.all(np.isfinite(d))
    assert abs(m.mean() - deg) < tol_mass and m.std(ddof=1) < 2.0
    assert abs(d.mean() - deg) < tol_domed and d.std(ddof=1) < 2.0
    # a stack laid right to the walls is flat across its width: no dome beyond a centimetre
    # (one kept off the walls holds less tow in the wall columns, and reads as a dome)
    flat = [mass_tilt_frame(*folded_stack(GEOM, TOW, deg, 0.06, seed=s, clearance_m=0.0),
                            GEOM, TOW)["dome_m"] for s in range(10)]
    assert abs(np.mean(flat)) < 0.01


def test_mass_surface_has_less_noise_than_the_grid_on_folded_stacks():
    grid, mass = [], []
    for deg in (-15.0, -5.0, 0.0, 5.0, 15.0):
        for s in range(10):
            p, a = folded_stack(GEOM, TOW, deg, 0.06, seed=s)
            grid.append(bed_tilt_frame(p, a, GEOM, TOW)["deg"] - deg)
            mass.append(mass_tilt_frame(p, a, GEOM, TOW)["deg"] - deg)
    rms = lambda e: math.sqrt(np.mean(np.square(e)))  # noqa: E731
    assert rms(mass) < 0.6 * rms(grid)


@pytest.mark.parametrize("deg", [-15.0, 5.0, 15.0])
def test_mass_surface_follows_a_shear(deg):
    # a level 8 cm stack sheared by deg: the angle moves by deg within 2 degrees on average
    # (measured: within 0.9), each stack within 4
    err = []
    for s in range(6):
        p, a = folded_stack(GEOM, TOW, 0.0, 0.08, seed=s)
        d0 = mass_tilt_frame(p, a, GEOM, TOW)["deg"]
        d1 = mass_tilt_frame(*shear_bed(p, a, GEOM, deg), GEOM, TOW)["deg"]
        err.append(d1 - d0 - expected_move_deg(d0, deg))
    assert abs(np.mean(err)) < 2.0 and np.max(np.abs(err)) < 4.0


def test_mass_surface_ignores_a_strand_and_needs_a_bed():
    seg = TOW.segment_length_m
    sy = np.arange(0.0, 0.4, seg)
    strand = np.stack([GEOM.a + 0.05 + 0.2 * sy, sy], axis=1)
    r = mass_tilt_frame(strand, np.full(len(sy), math.atan2(1.0, 0.2)), GEOM, TOW)
    assert math.isnan(r["deg"]) and math.isnan(r["deg_domed"])
    p, a = folded_stack(GEOM, TOW, 5.0, 0.07, seed=4)
    plain = mass_tilt_frame(p, a, GEOM, TOW)["deg"]
    x0 = GEOM.a + 0.7 * GEOM.width_m
    up = np.arange(0.08, 0.4, seg)
    with_strand = mass_tilt_frame(np.vstack([p, np.stack([np.full_like(up, x0), up], 1)]),
                                  np.concatenate([a, np.full(len(up), math.pi / 2)]), GEOM, TOW)
    assert with_strand["deg"] == pytest.approx(plain, abs=0.5)


def test_column_weights_follow_the_gap_at_the_wall():
    # a stack with the tow gone from the first 1.5 cm at the inner wall: that column counts
    # for little, and the fitted tilt stays that of the rest of the bed
    p, a = folded_stack(GEOM, TOW, 8.0, 0.07, seed=5)
    keep = p[:, 0] > GEOM.a + 0.015
    r = mass_tilt_frame(p[keep], a[keep], GEOM, TOW)
    assert r["weight"][0] < 0.5 and np.all(r["weight"][2:6] > 0.8)
    assert r["deg"] == pytest.approx(8.0, abs=2.5)


def test_summarise_mass_tilt_steady_statistics():
    t = 0.5 * np.arange(60)
    grid = np.where(np.arange(60) % 2, -5.0, -7.0)
    mass = np.full(60, 2.0)
    mass[:20] = np.nan
    s = summarise_mass_tilt(t, grid, mass, mass + 1.0, np.full(60, 0.07), np.full(60, 0.03),
                            fill_end_s=10.0)
    st = s["steady"]
    assert st["from_s"] == 10.0
    assert st["grid"]["n_frames"] == 40 and st["grid"]["mean_deg"] == pytest.approx(-6.0)
    assert st["mass"]["mean_deg"] == pytest.approx(2.0) and st["mass"]["beyond_noise"] == 1.0
    assert st["mass_domed"]["mean_deg"] == pytest.approx(3.0)
    assert st["grid"]["level_bias_deg"] == LEVEL_BIAS_DEG["grid"][0]
    assert s["mass_deg_mean"] == pytest.approx(2.0) and s["dome_mean_m"] == pytest.approx(0.03)
    assert len(s["mass_deg_series"]) == 60 and s["mass_deg_series"][0] is None


def test_noise_tests_on_stacks():
    frames = [folded_stack(GEOM, TOW, 0.0, 0.09, seed=s) for s in range(3)]
    res = noise_tests(frames, GEOM, TOW, angles_deg=(-10.0, 0.0, 10.0), move_m=0.003,
                      lift_m=0.0, cut_height_m=0.05, margin_m=0.005)
    assert res["n_frames"] == 3
    for name in ("grid", "mass", "mass_domed"):
        r = res[name]
        assert r["move"]["n"] == 3
        assert r["shear"]["0"]["mean"] == pytest.approx(0.0, abs=1e-9)
        assert r["cut"]["10"]["n"] >= 1
    # the mass surface on a flat cut: within 2 degrees of the plane
    assert abs(res["mass"]["cut"]["10"]["mean"]) < 2.0
    assert "[mass]" in format_noise(res)
