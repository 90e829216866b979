"""Where the bodies of a steady box are: what a zonal scene (the inlet column above a cut
replaced by its load) could save, measured on a run before building one.

The engine's step costs about in proportion to the bodies (segments) it moves, so cutting
the inlet column at a height y_c (m above the bend centre) saves at most the share of the
segments above it: a speed-up of 1 / (1 - share). Averaged over the frames of a window.

    python -m plaiting.bench.zones RUN.h5 [--from T] [--to T] [--cuts 0 0.1 0.2 0.3 0.4]
"""

from __future__ import annotations

import sys

import numpy as np

from dem.io.reader import open_run
from dem.io.runfile import read_frame
from plaiting.cli_help import Parser
from plaiting.geometry import JBoxGeometry


def inlet_shares(path: str, cuts_m, t_from: float = -np.inf, t_to: float = np.inf,
                 every: int = 4) -> dict:
    """Mean share of the segments in the inlet duct above each cut (m) over the frames in
    [t_from, t_to] (every ``every``-th frame). Returns ``{"frames", "segments_mean",
    "from_s", "to_s", "shares": {cut: share}}``."""
    with open_run(path) as f:
        g = JBoxGeometry.from_attrs(f["geometry"].attrs)
        t = f["frames/time_s"][:]
        idx = [i for i in range(len(t)) if t_from <= t[i] <= t_to][::every]
        shares = {float(c): [] for c in cuts_m}
        counts = []
        for i in idx:
            p = read_frame(f, i)["position_m"]
            if not len(p):
                continue
            inlet = (p[:, 0] <= -g.a) & (p[:, 1] > 0)
            counts.append(len(p))
            for c in shares:
                shares[c].append(np.count_nonzero(inlet & (p[:, 1] > c)) / len(p))
    return {"frames": len(counts), "segments_mean": float(np.mean(counts)) if counts else 0.0,
            "from_s": float(t[idx[0]]) if idx else None,
            "to_s": float(t[idx[-1]]) if idx else None,
            "shares": {c: float(np.mean(v)) if v else None for c, v in shares.items()}}


def main(argv=None) -> int:
    ap = Parser(prog="python -m plaiting.bench.zones",
                description=__doc__.split("\n\n")[0])
    ap.add_argument("run")
    ap.add_argument("--from", dest="t_from", type=float, default=-np.inf)
    ap.add_argument("--to", dest="t_to", type=float, default=np.inf)
    ap.add_argument("--cuts", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.3, 0.4])
    a = ap.parse_args(argv)
    r = inlet_shares(a.run, a.cuts, a.t_from, a.t_to)
    print(f"{r['frames']} frames, {r['from_s']}-{r['to_s']} s, "
          f"{r['segments_mean']:.0f} segments on average")
    print("| inlet cut (m) | share above | speed-up at most |\n|---|---|---|")
    for c, s in r["shares"].items():
        row = f"| {s:.0%} | {1 / (1 - s):.1f}x |" if s is not None else "| - | - |"
        print(f"| {c:g} {row}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
