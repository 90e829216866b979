"""Decorrelation of two forks of one packed state: ``python -m plaiting.bench.forks A.h5 B.h5``.

Reads two run files started from the same state (same ``start_state_sha256``, different
seeds), or, with ``--through T``, a run A that passed through the state B started from at
time T (A is the run that made it: from T on, A is what a same-seed fork would be), and
prints, for the bed tilt (per frame), the level (per level-control sample) and the
pull force (per step, averaged over the frame interval), the time after the state at which
the forks have parted as far as two independent samples
(:func:`plaiting.analysis.fork_divergence.decorrelation_time`).
"""

from __future__ import annotations

import json

import numpy as np

from dem.io.reader import open_run
from plaiting.analysis.fork_divergence import binned, decorrelation_time
from plaiting.cli_help import Parser
from plaiting.metrics import analyse_run


def _series(path: str) -> dict:
    m = analyse_run(path, ["bed_tilt"])
    bt = m.get("bed_tilt", {})
    with open_run(path) as f:
        t0 = float(f.attrs.get("start_time_s", 0.0))
        sha = str(f.attrs.get("start_state_sha256", ""))
        seed = int(f.attrs["seed"])
        s = f["series"]
        pull_t, pull = s["time_s"][:], s["pull_force_N"][:]
        lev = ({"t": f["level_control/time_s"][:], "x": f["level_control/level_m"][:]}
               if "level_control" in f else None)
    return {"t0": t0, "sha": sha, "seed": seed,
            "tilt_t": np.asarray(bt.get("deg_series_t", []), float),
            "tilt": np.asarray([np.nan if v is None else v for v in bt.get("deg_series", [])],
                               float),
            "pull_t": pull_t, "pull": pull, "level": lev}


def _common(ta, xa, tb, xb):
    """The two series on their common sample times (to a microsecond)."""
    ka = {round(float(t), 6): i for i, t in enumerate(ta)}
    kb = {round(float(t), 6): i for i, t in enumerate(tb)}
    times = sorted(set(ka) & set(kb))
    return (np.array(times), np.array([xa[ka[t]] for t in times]),
            np.array([xb[kb[t]] for t in times]))


def fork_decorrelation(path_a: str, path_b: str, window_s: float = 2.0,
                       frame_s: float = 0.5, through_s: float | None = None) -> dict:
    """Decorrelation times (s after the state) of tilt, level and pull force.
    ``through_s``: A is the run that made B's start state at that time (module docstring)."""
    a, b = _series(path_a), _series(path_b)
    if through_s is None:
        if a["sha"] != b["sha"] or not a["sha"]:
            raise ValueError("the two runs did not start from the same state")
        t0 = a["t0"]
    else:
        if abs(b["t0"] - through_s) > 1e-6 or not a["tilt_t"].size or \
                a["tilt_t"][0] > through_s + 1e-6:
            raise ValueError(f"B did not start at t = {through_s:g} s, or A's frames do not "
                             "cover that time")
        t0 = float(through_s)
    out = {"start_time_s": t0, "seeds": [a["seed"], b["seed"]], "window_s": window_s}
    t, x, y = _common(a["tilt_t"], a["tilt"], b["tilt_t"], b["tilt"])
    out["bed_tilt_deg"] = decorrelation_time(t, x, y, t0, window_s)
    if a["level"] is not None and b["level"] is not None:
        t, x, y = _common(a["level"]["t"], a["level"]["x"], b["level"]["t"], b["level"]["x"])
        out["level_m"] = decorrelation_time(t, x, y, t0, window_s)
    end = min(a["pull_t"][-1], b["pull_t"][-1])
    edges = np.arange(t0, end + 1e-9, frame_s)
    if len(edges) > 2:
        xa, xb = binned(a["pull_t"], a["pull"], edges), binned(b["pull_t"], b["pull"], edges)
        out["pull_force_N"] = decorrelation_time(0.5 * (edges[1:] + edges[:-1]), xa, xb, t0,
                                                 window_s)
    for k in ("bed_tilt_deg", "level_m", "pull_force_N"):
        if k in out:
            out[k] = {kk: v for kk, v in out[k].items() if kk != "rms_series"}
    return out


def main(argv=None) -> int:
    ap = Parser(prog="python -m plaiting.bench.forks",
                description=__doc__.splitlines()[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--window", type=float, default=2.0, help="RMS window (s)")
    ap.add_argument("--through", type=float, default=None, metavar="T",
                    help="A is the run that made B's start state at time T (s)")
    args = ap.parse_args(argv)
    print(json.dumps(fork_decorrelation(args.a, args.b, args.window,
                                        through_s=args.through), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
