"""A sweep's summary table: one row per run, as CSV and Parquet.

``DIR/summary.csv`` and ``DIR/summary.parquet`` hold the same rows: the varied parameters
first (``param.<key>``), then seed, status, the run's bookkeeping (index, name, file, skipped,
source: ``ran``, ``run file`` or ``ledger``; wall and task time, error, scenario digest,
trajectory fingerprint), the tilt statistics at the default threshold (``tilt.*``, see
:mod:`plaiting.analysis.tilt_stats`) and every scalar metric flattened (``bed_tilt.deg_mean``,
...). Both are written to temporary names and renamed, after every finished run.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from dem.io.atomic import write_bytes_atomic

SUMMARY_CSV = "summary.csv"
SUMMARY_PARQUET = "summary.parquet"
FIRST_COLUMNS = ["index", "name", "file", "seed", "status", "skipped", "source", "wall_s",
                 "task_s", "error", "scenario_sha256", "fingerprint"]


def flatten(obj: dict, prefix: str = "") -> dict:
    """Nested metrics to ``{'a.b': scalar}``; lists and None-only objects dropped."""
    out = {}
    for k, v in obj.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        elif isinstance(v, list):
            continue
        elif isinstance(v, bool) or v is None or isinstance(v, str):
            out[key] = v
        elif isinstance(v, int | float):
            out[key] = float(v)
    return out



def _columns(rows: list[dict]) -> list[str]:
    """The varied parameters first, then the seed and status, the run's bookkeeping, the tilt
    statistics and every other metric."""
    params = sorted({k for r in rows for k in r if k.startswith("param.")},
                    key=lambda k: min(list(r).index(k) for r in rows if k in r))
    cols = params + ["seed", "status"] + [c for c in FIRST_COLUMNS
                                          if c not in ("seed", "status")]
    rest = sorted({k for r in rows for k in r} - set(cols))
    tilt = [c for c in rest if c.startswith("tilt.")]
    return cols + tilt + [c for c in rest if not c.startswith("tilt.")]


def _csv_value(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


def write_summary(out_dir: Path, rows: list[dict]) -> None:
    """summary.csv and summary.parquet, each whole or not at all (:mod:`dem.io.atomic`: a
    unique temporary beside it, fsynced, renamed, the folder fsynced)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = sorted(rows, key=lambda r: r["index"])
    cols = _columns(rows)
    text = io.StringIO(newline="")
    w = csv.writer(text)
    w.writerow(cols)
    for r in rows:
        w.writerow([_csv_value(r.get(c)) for c in cols])
    write_bytes_atomic(out_dir / SUMMARY_CSV, text.getvalue().encode())
    data = {}
    for c in cols:
        vals = [r.get(c) for r in rows]
        vals = [None if isinstance(v, float) and math.isnan(v) else v for v in vals]
        kinds = {type(v) for v in vals if v is not None}
        if kinds <= {int, float} and float in kinds:
            vals = [None if v is None else float(v) for v in vals]
        elif len(kinds) > 1:
            vals = [None if v is None else str(v) for v in vals]
        data[c] = vals
    buf = pa.BufferOutputStream()
    pq.write_table(pa.table(data), buf)
    write_bytes_atomic(out_dir / SUMMARY_PARQUET, buf.getvalue().to_pybytes())


def read_summary(out_dir: str | Path) -> list[dict]:
    """Rows of a sweep's summary (Parquet; CSV when pyarrow cannot read it)."""
    d = Path(out_dir)
    try:
        import pyarrow.parquet as pq

        return pq.read_table(d / SUMMARY_PARQUET).to_pylist()
    except (OSError, ValueError, ImportError):
        with open(d / SUMMARY_CSV, newline="") as fh:
            return [dict(r) for r in csv.DictReader(fh)]


__all__ = ["flatten", "write_summary", "read_summary", "SUMMARY_CSV", "SUMMARY_PARQUET",
           "FIRST_COLUMNS"]
