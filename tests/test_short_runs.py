"""A short run says what it did not measure: no number, panel or sentence about a bed, a gap,
an order or a force it does not have; 'not measured (why)' instead, and in JSON a null with a
``<key>_reason`` (or the object's ``reason``) beside it."""

from __future__ import annotations

import numpy as np
import pytest

from plaiting.metrics_text import format_metrics
from plaiting.model1d.beside import beside_dem
from plaiting.report.dislocation_figs import fig_dislocations
from plaiting.report.html import not_measured
from tests.conftest import SMALL

RHO_STRAND = 0.33 / (0.15 * 0.3)  # lambda / (w c): a strand hanging down the inlet, kg/m^3


def _density(inlet_rho: list[float]) -> dict:
    s = 0.02 + 0.04 * np.arange(len(inlet_rho) + 5)
    rho = list(inlet_rho) + [30.0] * 5
    return {"s_m": s.tolist(), "kg_per_m3": rho, "ds_m": 0.04,
            "bend_start_s_m": float(s[len(inlet_rho)] - 0.02)}


def test_a_hanging_strand_is_no_inlet_column():
    m = {"density_profile": _density([RHO_STRAND] * 7), "bed_tilt": {"reason": "no bed"},
         "residence": {"reason": "no segment pulled off yet"}}
    out = beside_dem(SMALL, m)
    assert out["dem_inlet_fill_m"] is None and out["max_outlet_bed_at_dem_fill_m"] is None
    assert out["dem_inlet_fill_m_reason"].startswith("not measured: no inlet column")
    assert out["dem_outlet_bed_m"] is None and out["dem_outlet_bed_m_reason"].endswith("no bed")
    assert out["dem_stored_length_m_reason"] == "not measured: no segment pulled off yet"
    # the 1D model's own prediction is no measurement: it stays
    assert out["max_outlet_bed_m"] is not None


def test_a_column_is_read_where_it_starts():
    rho = [RHO_STRAND] * 4 + [90.0] * 3  # loose plaited tow in the inlet's lower 12 cm
    out = beside_dem(SMALL, {"density_profile": _density(rho)})
    top = _density(rho)["bend_start_s_m"] - (0.02 + 0.04 * 4 - 0.02)
    assert out["dem_inlet_fill_m"] == pytest.approx(top)
    assert "dem_inlet_fill_m_reason" not in out


def test_the_table_says_not_measured_and_why():
    text = format_metrics({
        "model1d": {"dem_inlet_fill_m": None,
                    "dem_inlet_fill_m_reason": "not measured: no inlet column", "x": 2.0},
        "inner_gap": {"fraction_of_bend": None, "n_frames_used": 0,
                      "reason": "not measured: no frame has an outlet bed"},
        "run": {"segment_steps_per_s": None}})
    lines = [" ".join(x.split()) for x in text.splitlines()]
    assert "dem_inlet_fill_m not measured (no inlet column)" in lines
    assert not any(x.startswith("dem_inlet_fill_m_reason") for x in lines)  # said once
    i = lines.index("[inner_gap]")
    assert lines[i + 1].startswith("reason not measured: no frame")  # the why heads it
    assert "fraction_of_bend not measured (see reason)" in lines
    assert "segment_steps_per_s n/a" in lines  # no reason given: nothing is claimed


def test_no_dislocation_panel_without_data(tmp_path):
    m = {"layer_order": {"bed_kendall_tau": None,
                         "bed_kendall_tau_reason": "not measured: no frame has an outlet bed",
                         "bed_order": {"series_t": [0.5, 1.0], "bed_tau_series": [None, None],
                                       "reason": "not measured: no frame has an outlet bed"},
                         "lift_depth_m": {"reason": "no pulled segment was seen"},
                         "out_of_sequence_m": {"counts": []}},
         "tension": {"mean_N": None, "spectrum_hz": [],
                     "reason": "pull-off never started (pull force 0 throughout)"}}
    notes, lines, section = fig_dislocations(m, tmp_path)
    assert section is None and not (tmp_path / "dislocations.png").exists()
    assert len(notes) == 4
    assert lines == [
        "Spatial layer order in the outlet bed: not measured (no frame has an outlet bed).",
        "Pull force: not measured (pull-off never started, pull force 0 throughout)."]


def test_only_the_panels_with_data_are_drawn(tmp_path):
    f = np.linspace(0.0, 10.0, 50)
    m = {"layer_order": {}, "tension": {"mean_N": 1.5, "std_N": 0.2, "spectrum_hz": f.tolist(),
                                        "spectrum_N2_per_hz": (1 + f).tolist(),
                                        "peak_frequencies_hz": []}}
    notes, lines, section = fig_dislocations(m, tmp_path)
    assert section is not None and (tmp_path / "dislocations.png").exists()
    assert len(notes) == 3 and not any(n.startswith("tension") for n in notes)
    assert lines[1].startswith("Pull force 1.5") and "no spectral peak" in lines[1]
    assert " Hz" not in lines[1]


def test_not_measured_wording():
    assert not_measured("not measured: no bed.") == "not measured (no bed)"
    assert not_measured("never started (force 0)") == "not measured (never started, force 0)"
