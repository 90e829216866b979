"""The noise floor and bias of the bed tilt estimators, measured on a run's own beds.

From the steady frames of a run (those after the fill, every ``every``-th one) three tests are
built for each estimator (:data:`ESTIMATORS`: the grid estimator of
:mod:`plaiting.analysis.bed_tilt`, the mass surface of :mod:`plaiting.analysis.bed_mass_tilt`
and the same with a dome term), with the beds of :mod:`plaiting.analysis.tilt_beds`:

- **move**: the outlet side of each frame lifted by ``move_m`` (7 mm, a third of a cell).
  The bed is the same, so is its tilt: the change of the angle is the estimator's own
  noise, from where the grid's cell edges fall across the tow;
- **shear**: the outlet side lifted by ``lift_m`` (4 cm, so no tow of the bed crosses the
  floor of the duct when it is sheared) and sheared by a known angle alpha. A line fit
  through the sheared surface gains tan(alpha) exactly, so the estimator's angle should move
  from d0 to atan(tan d0 + tan alpha); the error of that move, on the run's own rough surface,
  gives the bias against the true change (its mean) and the noise (its spread: of a
  difference of two estimates, so sqrt(2) times one estimate's noise where they are
  independent);
- **cut**: the lifted outlet side cut flat at alpha (the plane ``cut_height_m`` above the
  floor, plus the lift, at the duct centre), kept only where the plane lies at least
  ``margin_m`` under the lifted bed's surface in every column (grid estimator). The true
  tilt is alpha: the mean error is the bias, on a surface smoother than a free one.

Every figure comes with its count of frames. The numbers are docs/tilt_estimator.md's,
made by ``jbox tilt-noise RUN.h5``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

import numpy as np

from plaiting.geometry import JBoxGeometry

from .bed_mass_tilt import mass_tilt_frame
from .bed_tilt import bed_tilt_frame
from .common import TowShape
from .tilt_beds import cut_bed, cut_is_inside, shear_bed


def _domed(position, angle, geom, tow):
    r = mass_tilt_frame(position, angle, geom, tow)
    return {"deg": r["deg_domed"]}


ESTIMATORS: dict[str, Callable] = {"grid": bed_tilt_frame, "mass": mass_tilt_frame,
                                   "mass_domed": _domed}
ANGLES_DEG = (-15.0, -10.0, -5.0, 0.0, 5.0, 10.0, 15.0)
NO_CUT_M = 10.0  # a cut plane far above any bed: cut_bed then only lifts


def _stats(err: list[float]) -> dict:
    """n, mean, std, mean |err| and the 90th percentile of |err| of the finite values."""
    e = np.array([v for v in err if v is not None and math.isfinite(v)])
    out = {"n": int(len(e)), "mean": None, "std": None, "se": None, "abs_p50": None,
           "abs_p90": None}
    if len(e):
        out.update(mean=float(e.mean()), abs_p50=float(np.percentile(np.abs(e), 50)),
                   abs_p90=float(np.percentile(np.abs(e), 90)))
    if len(e) > 1:
        s = float(e.std(ddof=1))
        out.update(std=s, se=s / math.sqrt(len(e)))
    return out


def expected_move_deg(d0_deg: float, alpha_deg: float) -> float:
    """Change of a line fit's angle (deg) when its points are sheared by tan(alpha)."""
    k0 = math.tan(math.radians(d0_deg))
    return math.degrees(math.atan(k0 + math.tan(math.radians(alpha_deg)))) - d0_deg


def noise_tests(frames: Iterable[tuple[np.ndarray, np.ndarray]], geom: JBoxGeometry,
                tow: TowShape, estimators: dict[str, Callable] | None = None,
                angles_deg=ANGLES_DEG, move_m: float = 0.007, lift_m: float = 0.04,
                cut_height_m: float = 0.0, margin_m: float = 0.01) -> dict:
    """The move, shear and cut tests (module docstring) over frames (position, angle).

    Returns {estimator: {"move": stats, "shear": {alpha: stats}, "cut": {alpha: stats}}},
    stats as :func:`_stats` (errors in degrees), and "n_frames".
    """
    est = ESTIMATORS if estimators is None else estimators
    out = {name: {"move": [], "shear": {a: [] for a in angles_deg},
                  "cut": {a: [] for a in angles_deg}} for name in est}
    n = 0
    for pos, ang in frames:
        n += 1
        lifted = cut_bed(pos, ang, geom, 0.0, NO_CUT_M, lift_m)
        surf = bed_tilt_frame(*lifted, geom, tow)
        moved = cut_bed(pos, ang, geom, 0.0, NO_CUT_M, move_m)
        inside = {a: cut_is_inside(surf["surface_x_m"], surf["surface_y_m"], geom, a,
                                   cut_height_m + lift_m, margin_m) for a in angles_deg}
        for name, fn in est.items():
            r = out[name]
            r["move"].append(fn(*moved, geom, tow)["deg"] - fn(pos, ang, geom, tow)["deg"])
            d0 = fn(*lifted, geom, tow)["deg"]
            for a in angles_deg:
                if math.isfinite(d0):
                    d1 = fn(*shear_bed(*lifted, geom, a), geom, tow)["deg"]
                    r["shear"][a].append(d1 - d0 - expected_move_deg(d0, a))
                if inside[a]:
                    c = cut_bed(*lifted, geom, a, cut_height_m + lift_m)
                    r["cut"][a].append(fn(*c, geom, tow)["deg"] - a)
    res = {"n_frames": n, "move_m": move_m, "lift_m": lift_m, "cut_height_m": cut_height_m,
           "margin_m": margin_m}
    for name, r in out.items():
        res[name] = {"move": _stats(r["move"]),
                     "shear": {f"{a:g}": _stats(v) for a, v in r["shear"].items()},
                     "cut": {f"{a:g}": _stats(v) for a, v in r["cut"].items()}}
    return res


def steady_frames(f, from_s: float, every: int = 1):
    """(t, position, angle) of the frames of an open run file at t >= from_s, every
    ``every``-th one (the layout of dem/io/runfile.py)."""
    fr = f["frames"]
    t = fr["time_s"][:]
    start, count = fr["start"][:], fr["count"][:]
    picked = [k for k in range(min(len(t), len(start), len(count))) if t[k] >= from_s]
    for k in picked[::max(1, int(every))]:
        s, c = int(start[k]), int(count[k])
        yield (float(t[k]), fr["position_m"][s: s + c].astype(np.float64),
               fr["angle_rad"][s: s + c].astype(np.float64))


def format_noise(res: dict) -> str:
    """The tests as plain-text tables, one per estimator."""
    def cell(s):
        if not s["n"]:
            return "    -      "
        sd = f"{s['std']:.2f}" if s["std"] is not None else "-"
        return f"{s['mean']:+6.2f} {sd:>5s} ({s['n']})"

    lines = [f"{res['n_frames']} frames; move {res['move_m'] * 1e3:g} mm; lift "
             f"{res['lift_m'] * 1e2:g} cm; errors in degrees: mean std (frames)"]
    for name in ESTIMATORS:
        if name not in res:
            continue
        r = res[name]
        m = r["move"]
        lines.append(f"[{name}] move: std {m['std']:.2f}, |change| p50 {m['abs_p50']:.2f} "
                     f"p90 {m['abs_p90']:.2f} ({m['n']})" if m["n"] > 1 else f"[{name}] move: -")
        lines.append("  alpha   shear                cut")
        for a in r["shear"]:
            lines.append(f"  {float(a):+5.0f}   {cell(r['shear'][a])}   {cell(r['cut'][a])}")
    return "\n".join(lines)


__all__ = ["ESTIMATORS", "ANGLES_DEG", "noise_tests", "steady_frames", "expected_move_deg",
           "format_noise"]
