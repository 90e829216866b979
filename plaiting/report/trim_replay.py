"""What another tilt trim would command on the readings a run's sensor took (open loop).

A tilt-feedback run logs every sensor reading (time, measured tilt) and the speed ratio its
law returned: the ``controller`` table of its run file and of its ledger entry. Replaying the
readings through the trim's law (:class:`plaiting.sim.tilt_feedback.TiltController`) with
other settings shows what that law would have commanded on the same readings:
- the share of samples it sits at a limit;
- how much it moves the nip from one sample to the next (the ratio's sd);
- where its mean goes.

With the run's own settings the replay gives back the logged ratios, which checks the replay
(``max_diff_own``).

It is open loop: the bed did not answer the replayed commands. So it tunes the law's response
to the bed's signal, not the law's effect on the tilt, which takes runs. Under level control
the level loop sets the base speed and the trim multiplies it. The level loop's integral
takes back any lasting change of the mean speed (it holds the level, so V = U on average), so
a trim can only act through how the nip speed follows the tilt in time.

    python -m plaiting.report.trim_replay results/tilt_answer [--from 260] [--to T]
        [--average 0 5 10 20] [--kp K] [--ki K] [--json]

Reads ledger entries (a folder of them, or entry files) that hold a ``controller`` table.
"""

from __future__ import annotations

import json
import sys
import tomllib
from pathlib import Path

import numpy as np

from plaiting.cli_help import Parser, print_report
from plaiting.sim.pi_law import PILaw
from plaiting.sim.tilt_feedback import TiltController

AVERAGES_S = (0.0, 5.0, 10.0, 20.0)


class ReplayError(ValueError):
    """A bad argument: the message names it and the fix."""


def replay(time_s, measured_deg, settings: dict, average_s: float | None = None,
           **gains) -> np.ndarray:
    """The speed ratios (N,) the trim of ``settings`` (a ``[tilt_feedback]`` table; ``gains``
    override its keys, ``average_s`` its window) returns on readings ``measured_deg`` (N,)
    taken at ``time_s`` (N,) s, in order; the noise is already in the readings."""
    c = {**settings, **gains}
    law = PILaw(float(c.get("kp_per_deg", 0.02)), float(c.get("ki_per_deg_s", 0.0)),
                float(c.get("min_ratio", 0.8)), float(c.get("max_ratio", 1.2)))
    ctl = TiltController(law, 1.0, float(c.get("sample_period_s", 1.0)), 0.0,
                         float(c.get("setpoint_deg", 0.0)), np.random.default_rng(0),
                         average_s=float(c.get("average_s", 0.0) if average_s is None
                                         else average_s))
    return np.array([ctl.sample(float(t), float(m)) for t, m in
                     zip(time_s, measured_deg, strict=True)])


def _figures(r: np.ndarray, w: np.ndarray, lo: float, hi: float) -> dict:
    x = r[w]
    if not x.size:
        return {"n": 0, "at_limit": None, "sd": None, "mean": None}
    return {"n": int(x.size), "at_limit": float(np.mean((x <= lo + 1e-12) | (x >= hi - 1e-12))),
            "sd": float(x.std()), "mean": float(x.mean())}


def entry_replay(entry: dict, averages_s=AVERAGES_S, from_s: float | None = None,
                 to_s: float | None = None, **gains) -> dict | None:
    """One ledger entry's readings replayed at each window of ``averages_s`` (and ``gains``):
    per window the share at a limit, the ratio's sd and mean over the samples at from_s <= t
    <= to_s; ``logged``, the same of the run's own ratios; ``max_diff_own``, the largest
    difference of the replay with the run's own settings from the logged ratios. None when
    the entry has no controller table."""
    ctl = (entry.get("series") or {}).get("controller") or {}
    if not ctl.get("time_s"):
        return None
    t = np.asarray(ctl["time_s"], float)
    m = np.asarray([np.nan if v is None else v for v in ctl["tilt_measured_deg"]], float)
    logged = np.asarray(ctl["speed_ratio"], float)
    settings = tomllib.loads(entry.get("scenario_toml") or "").get("tilt_feedback") or {}
    c = {**settings, **gains}
    lo, hi = float(c.get("min_ratio", 0.8)), float(c.get("max_ratio", 1.2))
    w = (t >= (-np.inf if from_s is None else from_s - 1e-9)) & \
        (t <= (np.inf if to_s is None else to_s + 1e-9))
    own = replay(t, m, settings)
    return {"name": entry.get("name"), "seed": entry.get("seed"), "settings": settings,
            "gains": gains, "logged": _figures(logged, w, lo, hi),
            "max_diff_own": float(np.max(np.abs(own - logged))) if own.size else None,
            "mean_reading_deg": float(np.nanmean(m[w])) if w.any() else None,
            "by_average_s": {float(a): _figures(replay(t, m, settings, a, **gains), w, lo, hi)
                             for a in averages_s}}


def _entries(paths: list[str]) -> list[dict]:
    files = []
    for p in map(Path, paths):
        if p.is_dir():
            files += sorted(q for q in p.glob("*.json") if q.name != "sweep.json")
        elif p.is_file():
            files.append(p)
        else:
            raise ReplayError(f"entries: {p} is neither a ledger folder nor an entry file; "
                              "give results/<sweep>/ or its .json entries")
    entries = [json.loads(f.read_text()) for f in files]
    # a run a guard stopped is entered as its outcome, not as a run to measure
    return [e for e in entries if e.get("status", "complete") == "complete"]


def markdown(rows: list[dict]) -> str:
    lines = ["| run | seed | mean reading | logged: at a limit / sd / mean | replayed with "
             "its settings (max diff) | average_s: at a limit / sd / mean |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lg = r["logged"]
        by = "; ".join(f"{a:g} s: {f['at_limit']:.0%} / {f['sd']:.3f} / {f['mean']:.3f}"
                       for a, f in r["by_average_s"].items() if f["n"])
        lines.append(f"| {r['name']} | {r['seed']} | {r['mean_reading_deg']:+.2f}° | "
                     f"{lg['at_limit']:.0%} / {lg['sd']:.3f} / {lg['mean']:.3f} | "
                     f"{r['max_diff_own']:.1e} | {by} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = Parser(prog="python -m plaiting.report.trim_replay",
                description=__doc__.split("\n\n")[0])
    ap.add_argument("entries", nargs="+", help="a ledger folder or ledger entry files")
    ap.add_argument("--from", dest="from_s", type=float, default=None, help="window start (s)")
    ap.add_argument("--to", dest="to_s", type=float, default=None, help="window end (s)")
    ap.add_argument("--average", type=float, nargs="+", default=list(AVERAGES_S),
                    help="averaging windows to replay (s; default 0 5 10 20)")
    ap.add_argument("--kp", type=float, default=None, help="proportional gain (1/deg)")
    ap.add_argument("--ki", type=float, default=None, help="integral gain (1/(deg s))")
    ap.add_argument("--json", action="store_true", help="print JSON instead of markdown")
    a = ap.parse_args(argv)
    gains = {k: v for k, v in (("kp_per_deg", a.kp), ("ki_per_deg_s", a.ki)) if v is not None}

    def replay() -> list[dict]:
        if any(x < 0 for x in a.average):
            raise ReplayError("--average: windows are >= 0 s; give e.g. --average 0 10")
        rows = [r for e in _entries(a.entries)
                if (r := entry_replay(e, a.average, a.from_s, a.to_s, **gains)) is not None]
        if not rows:
            raise ReplayError("entries: none holds a controller table; give tilt-feedback "
                              "runs' entries")
        return rows

    return print_report(replay, markdown, a.json, (ReplayError, json.JSONDecodeError))


if __name__ == "__main__":
    sys.exit(main())
