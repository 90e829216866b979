"""The 1D model's prediction beside a DEM run's measurements (``jbox analyse``: ``model1d``).

From the run file's own scenario (its ``scenario_toml``): the 1D steady state of that box, at
the inlet column height the run ended with (read from its density profile: the highest slab of
the inlet holding at least half the inlet's mean density) and at the full inlet, beside what
the DEM measured: outlet bed height (bed_tilt's mean, None when no bed formed), stored length /
U (residence), the inlet column's top. Small on purpose: the analysers do the measuring.

A DEM number the run does not have is None with a ``<key>_reason`` beside it: no outlet bed,
nothing pulled off, or no inlet column. The inlet holds a column only when some slab of it
reaches half the loose density the 1D model takes for plaited tow (``rho_loose``); a strand
hanging from the feed (λ / (w c), a few kg/m³) is not a column, and without this test its even
density would read as an inlet filled to the top.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np

from plaiting.errors import InputError

COLUMN_FRACTION = 0.5  # an inlet slab is column when it reaches this share of rho_loose


def _inlet_fill_m(density: dict, rho_loose: float | None = None) -> float | None:
    """Top of the inlet column (m above the bend centre) from a density profile result; None
    when the inlet holds no column (no slab at ``COLUMN_FRACTION`` of ``rho_loose``, kg/m³)."""
    s, rho = density.get("s_m"), density.get("kg_per_m3")
    h = density.get("bend_start_s_m")
    if not s or rho is None or h is None:
        return None
    s = np.asarray(s, float)
    rho = np.asarray([np.nan if v is None else v for v in rho], float)
    rho = np.where(np.isfinite(rho), rho, 0.0)
    inlet = s < h
    if not inlet.any():
        return None
    if rho_loose is not None and not (rho[inlet] >= COLUMN_FRACTION * rho_loose).any():
        return None  # tow passing through (a hanging strand), not a column
    ref = float(np.mean(rho[inlet][rho[inlet] > 0])) if (rho[inlet] > 0).any() else 0.0
    full = np.flatnonzero(inlet & (rho >= 0.5 * ref))
    if not len(full) or ref <= 0:
        return None
    ds = float(density.get("ds_m", 0.0))
    return float(h - (s[full[0]] - 0.5 * ds))


def beside_dem(scenario_toml: str, metrics: dict) -> dict:
    """1D prediction and the DEM's numbers side by side; ``metrics`` the run's analysis."""
    from plaiting.model1d.params import params_from_scenario
    from plaiting.model1d.solve import push, steady
    from plaiting.scenario import validate
    from plaiting.scenario_stored import stored_scenario_tables

    try:
        scn = validate(stored_scenario_tables(scenario_toml), "run file scenario")
        prm = params_from_scenario(scn, "run file scenario")
    except (InputError, tomllib.TOMLDecodeError) as exc:
        return {"reason": f"no 1D model for this run: {exc}"}
    full = steady(prm, n=61)
    rho_loose = prm.density.rho_loose_kg_per_m3
    dem_fill = _inlet_fill_m(metrics.get("density_profile") or {}, rho_loose)
    at_fill = None
    if dem_fill is not None and 0 < dem_fill <= prm.inlet_height_m:
        at_fill = push(prm, dem_fill).max_outlet_bed_m
    bt = metrics.get("bed_tilt") or {}
    bed = bt.get("bed_height_mean_m")
    res = metrics.get("residence") or {}
    tau_full = full.residence_time_s
    reasons = {}  # why a DEM number is missing: <key>_reason beside <key>
    if dem_fill is None:
        reasons["dem_inlet_fill_m_reason"] = reasons["max_outlet_bed_at_dem_fill_m_reason"] = (
            "not measured: no inlet column, no slab of the inlet reaches "
            f"{COLUMN_FRACTION:g} x the loose density {rho_loose:.3g} kg/m³")
    if bed is None:
        reasons["dem_outlet_bed_m_reason"] = "not measured: " + bt.get("reason",
                                                                       "no outlet bed")
    for key in ("dem_stored_length_m", "dem_stored_over_u_s"):
        if res.get(key.removeprefix("dem_")) is None:
            reasons[f"{key}_reason"] = "not measured: " + res.get("reason",
                                                                  "nothing pulled off")
    return {
        "max_outlet_bed_m": full.max_outlet_bed_m,
        "jams": full.jams,
        "residence_time_s": None if tau_full is None or not math.isfinite(tau_full)
        else tau_full,
        "stored_length_m": full.stored_length_m,
        "dem_inlet_fill_m": dem_fill,
        "max_outlet_bed_at_dem_fill_m": at_fill,
        "dem_outlet_bed_m": bed,
        "dem_stored_length_m": res.get("stored_length_m"),
        "dem_stored_over_u_s": res.get("stored_over_u_s"),
        "lateral_stress_ratio": prm.K,
        "bend_inner_stress_ratio": prm.K_inner,
        "note": "1D: inlet full, bed at the tallest the push holds (docs/model1d.md); DEM: as run",
        **reasons,
    }


def profiles_beside(scenario_toml: str, density: dict) -> list[dict]:
    """1D density profiles to draw over a DEM run's (``jbox report``): the steady state with
    the inlet full and, when the run's inlet column top can be read from ``density`` (its
    density_profile result), the steady state at that column height. Each item has ``label``,
    ``s_m`` and ``rho_kg_per_m3`` (equal-length lists; s from the inlet top, as the DEM's);
    empty when the run's scenario has no 1D model."""
    from plaiting.model1d.params import params_from_scenario
    from plaiting.model1d.solve import steady
    from plaiting.scenario import validate
    from plaiting.scenario_stored import stored_scenario_tables

    try:
        scn = validate(stored_scenario_tables(scenario_toml), "run file scenario")
        prm = params_from_scenario(scn, "run file scenario")
    except (InputError, tomllib.TOMLDecodeError):
        return []
    out = []
    fills = [("1D, inlet full", prm.inlet_height_m)]
    dem_fill = _inlet_fill_m(density, prm.density.rho_loose_kg_per_m3)
    if dem_fill is not None and 0 < dem_fill < prm.inlet_height_m:
        fills.append((f"1D, column top at the run's {dem_fill:.2f} m", dem_fill))
    for label, fill in fills:
        st = steady(prm.with_(inlet_fill_m=fill), n=121)
        out.append({"label": label, "s_m": st.s_m.tolist(),
                    "rho_kg_per_m3": np.asarray(st.rho_kg_per_m3, float).tolist()})
    return out
