"""Error against wall time: one case rerun at several solver settings.

:data:`LADDERS` holds each case's rungs (dt, iterations, substeps), cheapest first. Each rung
is the case's scenario with ``--set solver.*`` overrides on top of the user's; each row keeps
the error the tolerance applies to, the wall time and whether it passed. :func:`write_ladder`
writes ``<case>_ladder.csv`` and a log-log ``<case>_ladder.png`` (error against wall time).
"""

from __future__ import annotations

import csv
from pathlib import Path

from plaiting.validation import case_module, run_case

# (dt_s, iterations, substeps), or (label, [overrides]) for a case without a DEM solver
LADDERS = {
    "capstan": [(2e-3, 10, 1), (1e-3, 10, 1), (5e-4, 20, 1), (2.5e-4, 50, 1),
                (1e-3, 50, 4)],
    "hanging_chain": [(2e-3, 10, 1), (1e-3, 10, 1), (1e-3, 50, 1), (5e-4, 20, 1),
                      (1e-3, 10, 4)],
    "janssen": [(1e-3, 10, 1), (5e-4, 10, 1), (5e-4, 30, 1), (1e-3, 10, 4)],
    # the deep column's other remedies (lid, thicker links, biases): deep_column.REMEDIES
    "deep_column": [(8e-4, 10, 1), (8e-4, 40, 1), (8e-4, 10, 4), (8e-4, 20, 2),
                    (8e-4, 30, 4)],
    "laying": [(1.6e-3, 10, 1), (8e-4, 10, 1), (4e-4, 10, 1), (8e-4, 30, 1)],
    # the thin chain under kPa: substeps hold it (at 4 capsules cross above ~2 kPa)
    "compaction": [(8e-4, 10, 4), (8e-4, 10, 8), (8e-4, 30, 8), (4e-4, 10, 8)],
    # exact by construction at any stable setting: the rungs show what it costs
    "mass_balance": [(8e-4, 10, 1), (4e-4, 10, 1), (8e-4, 30, 1), (8e-4, 10, 2)],
    # the 1D model does not read [solver]: its rungs show the same error at every setting
    "model1d": [(8e-4, 10, 1), (4e-4, 10, 1), (8e-4, 30, 1), (8e-4, 10, 2)],
    # the steady tow line has no DEM solver: its rungs are the ODE tolerance
    "towline": [(f"rtol {r:g}", [f"towline.rtol={r}"]) for r in (1e-4, 1e-6, 1e-8, 1e-10)],
    # the continuum model's rungs scale every mesh of its checks
    "continuum": [(f"mesh x{r:g}", [f"continuum_check.resolution={r}"])
                  for r in (0.5, 0.75, 1.0, 1.5)],
}
FIELDS = ["case", "rung", "dt_s", "iterations", "substeps", "error", "tolerance", "passed",
          "wall_s", "measured", "expected"]


def ladder(name: str, overrides: list[str] | None = None,
           rungs: list[tuple[float, int, int]] | None = None) -> list[dict]:
    """Rows (one per rung) of the case's error and wall time."""
    case_module(name)
    rows = []
    for rung in rungs or LADDERS[name]:
        if len(rung) == 2:  # (label, overrides)
            label, extra = rung
            dt = it = sub = None
        else:
            dt, it, sub = rung
            label = f"dt {dt:g}, it {it}, sub {sub}"
            extra = [f"solver.dt_s={dt}", f"solver.iterations={it}", f"solver.substeps={sub}"]
        r = run_case(name, list(overrides or []) + list(extra))
        rows.append({"case": name, "rung": label, "dt_s": dt, "iterations": it, "substeps": sub,
                     "error": r["error"], "tolerance": r["tolerance"], "passed": r["passed"],
                     "wall_s": r["wall_s"], "measured": r["measured"],
                     "expected": r["expected"]})
    return rows


def write_ladder(rows: list[dict], out_dir: str | Path) -> tuple[Path, Path]:
    """Write the rows as CSV and a log-log PNG; returns (csv path, png path)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    name = rows[0]["case"]
    csv_path, png_path = out / f"{name}_ladder.csv", out / f"{name}_ladder.png"
    with csv_path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: r[k] for k in FIELDS})
    fig, ax = plt.subplots(figsize=(5, 4))
    floor = 1e-12  # a zero error cannot be drawn on a log axis
    for r in rows:
        ax.loglog(max(r["wall_s"], 1e-6), max(r["error"], floor), "o",
                  color="tab:green" if r["passed"] else "tab:red")
        ax.annotate(r["rung"],
                    (max(r["wall_s"], 1e-6), max(r["error"], floor)), fontsize=7)
    ax.axhline(rows[0]["tolerance"], ls="--", color="grey", label="tolerance")
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("error" + (" (rad)" if name == "hanging_chain" else " (relative)"))
    ax.set_title(f"{name}: error against wall time")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png_path, dpi=100)
    plt.close(fig)
    return csv_path, png_path
