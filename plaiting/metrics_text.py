"""Metrics as text: the indented listing ``jbox analyse`` prints.

:func:`format_metrics` turns a metrics dict (``plaiting.metrics.analyse_run``) into
``name  value`` lines: nested objects as sections, a series as its length and range (never a
raw list), a value the run does not have as 'not measured (why)' where the analyser said why.
:func:`format_number` writes one number for people (4 significant digits, integers whole).
"""

from __future__ import annotations

import math


def format_number(v) -> str:
    """A metric for people: 4 significant digits, integers whole, None / NaN as n/a."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if isinstance(v, bool) or not isinstance(v, int | float):
        return str(v) if str(v) else "-"
    if isinstance(v, int) or (float(v).is_integer() and abs(v) < 1e15):
        return str(int(v))
    a = abs(v)
    if 1e-3 <= a < 1e5:
        return f"{v:.4g}"
    return f"{v:.3e}"


def format_metrics(res: dict, indent: str = "") -> str:
    """Metrics as indented 'name  value' lines: nested objects as sections, series as their
    length and range, never a raw dict or list. A value the run does not have (None) reads
    'not measured (why)' where the analyser gave a reason (``<key>_reason``, or the object's
    ``reason``, which then heads its section), else 'n/a'."""
    lines = []
    reason = res.get("reason") if isinstance(res.get("reason"), str) else None
    if reason:  # the why first, then the values it explains
        res = {"reason": reason, **{k: v for k, v in res.items() if k != "reason"}}
    for key, val in res.items():
        base = key.removesuffix("_reason")
        if base != key and base in res and res[base] is None:
            continue  # said on the line of the value it explains
        if val is None and (res.get(f"{key}_reason") or reason):
            why = (res.get(f"{key}_reason") or "").removeprefix("not measured: ")
            lines.append(f"{indent}{key:30s} not measured ({why or 'see reason'})")
            continue
        if isinstance(val, dict):
            lines.append(f"{indent}[{key}]" if not indent else f"{indent}{key}:")
            lines.append(format_metrics(val, indent + "  "))
        elif isinstance(val, list | tuple):
            nums = [x for x in val if isinstance(x, int | float) and not isinstance(x, bool)
                    and math.isfinite(x)]
            gaps = [x for x in val if x is None or (isinstance(x, float) and not math.isfinite(x))]
            if not val or len(nums) + len(gaps) < len(val):
                lines.append(f"{indent}{key:30s} {len(val)} entries")
            elif not nums:
                lines.append(f"{indent}{key:30s} {len(val)} values, none measured")
            else:
                some = f", {len(nums)} measured" if gaps else ""
                lines.append(f"{indent}{key:30s} {len(val)} values{some}, "
                             f"{format_number(min(nums))} to {format_number(max(nums))}")
        else:
            lines.append(f"{indent}{key:30s} {format_number(val)}")
    return "\n".join(x for x in lines if x)


__all__ = ["format_number", "format_metrics"]
