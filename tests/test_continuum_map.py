"""The continuum model's regime map (plaiting.continuum.regime_map): a 2-point map of the
plant on a coarse mesh, its table and figure, and the levers' overrides and bad input."""

from __future__ import annotations

import math

import pytest

from plaiting.continuum import regime_map as rm
from plaiting.errors import InputError

COARSE = ["continuum.cell_size_m=0.1", "continuum.regularisation=0.01"]
PLANT = "scenarios/plant.toml"


def test_overrides_keep_b_over_a_and_the_depth_ratio():
    sets = rm.overrides({"width_m": 0.4, "b_over_a": 5.0, "inlet_height_m": 2.0,
                         "wall_friction": 0.1})
    vals = dict(s.split("=") for s in sets)
    assert float(vals["jbox.inner_radius_m"]) == pytest.approx(0.1)  # b = 0.5, b/a = 5
    assert float(vals["jbox.depth_m"]) == pytest.approx(0.8)
    with pytest.raises(InputError, match="b/a > 1"):
        rm.overrides({"width_m": 0.4, "b_over_a": 1.0, "inlet_height_m": 2.0,
                      "wall_friction": 0.1})
    with pytest.raises(InputError, match="use one of"):
        rm.star_points({k: 1.0 for k in rm.LEVERS}, {"height": (1.0,)})


def test_two_point_map_of_the_plant(tmp_path):
    res = rm.star(PLANT, {"wall_friction": (0.2, 0.3)}, COARSE)
    base = res["base"]
    assert base["b_over_a"] == pytest.approx(3.5) and base["wall_friction"] == 0.3
    rows = res["rows"]
    assert len(rows) == 2  # the base (mu_w 0.3) and mu_w 0.2; 0.3 is not repeated
    assert [r["wall_friction"] for r in rows] == [0.3, 0.2]
    for r in rows:
        assert set(rm.LEVERS) | set(rm.ANSWERS) <= set(r)
        assert all(math.isfinite(r[k]) for k in rm.ANSWERS)
        assert -1.0 < r["flux_asymmetry"] < 1.0
        assert 0.0 <= r["bend_gap_fraction"] <= 1.0
    line = rm.lines(res)["wall_friction"]
    assert [r["wall_friction"] for r in line] == [0.2, 0.3]
    assert len(rm.table(res).splitlines()) == 2 + len(rows)
    png = tmp_path / "map.png"
    rm.figure(res, str(png))
    assert png.stat().st_size > 1000
