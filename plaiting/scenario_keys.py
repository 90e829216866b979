"""The scenario key reference, generated from the schema: ``jbox keys`` and
``docs/scenario-keys.md`` print the same table.

Every key of every section of :class:`plaiting.scenario.ScenarioDef` with its unit (read from
the SI suffix of its name: ``_m``, ``_s``, ``_m_per_min``, ...), its default, its allowed range
(the schema's bounds) and its meaning (the field's description). Nothing here is typed in
twice: a key added to the schema appears in the command and, after
``python -m plaiting.scenario_keys > docs/scenario-keys.md``, in the doc (a test checks the doc
is current).
"""

from __future__ import annotations

import re

import annotated_types as at

from plaiting.scenario import SECTIONS

# a name's unit is the first suffix that matches, so a suffix stands before every shorter one
# it ends with (_N_m_per_rad before _rad, _N_m before _m, _kg_per_m3 before _kg_per_m)
_SUFFIX_UNITS = (
    ("_N_m_per_rad", "N m/rad"), ("_m_per_min", "m/min"), ("_m_per_s", "m/s"), ("_Pa_s", "Pa s"),
    ("_kg_per_m3", "kg/m³"), ("_kg_per_m", "kg/m"), ("_per_deg_s", "1/(deg s)"),
    ("_per_deg", "1/deg"), ("_per_s", "1/s"), ("_N_m", "N m"), ("_m2", "m²"), ("_kg", "kg"),
    ("_hz", "Hz"), ("_Pa", "Pa"), ("_deg", "deg"), ("_rad", "rad"), ("_N", "N"), ("_J", "J"),
    ("_m", "m"), ("_s", "s"),
)
_NAMED_UNITS = {"bending_stiffness": "N m²", "seed": "", "iterations": "", "substeps": "",
                "broad_phase": "", "damping": "1"}


def unit_of(name: str, annotation) -> str:
    """The unit of key ``name`` ('' for flags and names, '1' for pure numbers)."""
    if name in _NAMED_UNITS:
        return _NAMED_UNITS[name]
    for suffix, unit in _SUFFIX_UNITS:
        if name.endswith(suffix):
            return unit
    args = getattr(annotation, "__args__", ())
    if annotation is bool or "bool" in str(annotation) or "str" in str(annotation) or (
            args and all(isinstance(a, str) for a in args)):
        return ""  # flags, names, choices (a Literal) and paths have no unit
    return "1"


def _range(field) -> str:
    lo = hi = ""
    for m in field.metadata:
        if isinstance(m, at.Gt):
            lo = f"> {m.gt:g}"
        elif isinstance(m, at.Ge):
            lo = f"≥ {m.ge:g}"
        elif isinstance(m, at.Lt):
            hi = f"< {m.lt:g}"
        elif isinstance(m, at.Le):
            hi = f"≤ {m.le:g}"
    args = getattr(field.annotation, "__args__", ())
    if args and all(isinstance(a, str) for a in args):  # a Literal
        return " | ".join(args)
    if field.annotation is bool:
        return "true | false"
    return ", ".join(p for p in (lo, hi) if p) or "any"


def _default(field) -> str:
    d = field.default
    if d is None:
        return "unset"  # the meaning says what an unset key does
    if isinstance(d, bool):
        return "true" if d else "false"
    if isinstance(d, float):
        return f"{d:.6g}"
    if isinstance(d, str):
        return f'"{d}"'
    return str(d)


def key_rows() -> list[dict]:
    """One dict per key: key ('section.name'), unit, default, range, meaning."""
    rows = []
    for section, model in SECTIONS.items():
        for name, field in model.model_fields.items():
            rows.append({"key": f"{section}.{name}", "unit": unit_of(name, field.annotation),
                         "default": _default(field), "range": _range(field),
                         "meaning": " ".join((field.description or "").split())})
    return rows


def sections() -> dict[str, str]:
    """{section: first sentence of its docstring}, without '(see ...)' pointers."""
    out = {}
    for s, m in SECTIONS.items():
        text = " ".join((m.__doc__ or "").split())
        text = re.sub(r"\s*\(see [^)]*\)", "", text)
        out[s] = text.split(". ")[0].rstrip(".") + "."
    return out


def text_table(section: str | None = None) -> str:
    """The table for a terminal (``jbox keys``), optionally one section only."""
    rows = [r for r in key_rows() if section is None or r["key"].split(".")[0] == section]
    w = {k: max(len(k), *(len(r[k]) for r in rows)) for k in ("key", "unit", "default",
                                                             "range")}
    head = (f"{'key':{w['key']}}  {'unit':{w['unit']}}  {'default':{w['default']}}  "
            f"{'range':{w['range']}}  meaning")
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['key']:{w['key']}}  {r['unit']:{w['unit']}}  "
                     f"{r['default']:{w['default']}}  {r['range']:{w['range']}}  {r['meaning']}")
    return "\n".join(lines)


def markdown() -> str:
    """docs/scenario-keys.md, section by section."""
    out = ["# Scenario keys", "",
           "Every key a scenario file (or `--set section.key=value`) takes, generated from "
           "the schema",
           "by `python -m plaiting.scenario_keys > docs/scenario-keys.md`; `jbox keys` prints "
           "the same.",
           "Units are SI; `1` is a pure number. An `unset` default means the key is optional: "
           "its meaning says",
           "what is used without it. Validation scenes (`jbox validate`) add their own "
           "sections, described with each case.", ""]
    heads = sections()
    rows = key_rows()
    for section in SECTIONS:
        out += [f"## [{section}]", "", heads[section], "",
                "| key | unit | default | range | meaning |", "|---|---|---|---|---|"]
        for r in rows:
            if r["key"].split(".")[0] == section:
                meaning = r["meaning"].replace("|", "\\|")
                rng = r["range"].replace("|", "\\|")
                out.append(f"| `{r['key']}` | {r['unit']} | {r['default']} | {rng} | "
                           f"{meaning} |")
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":
    print(markdown(), end="")
