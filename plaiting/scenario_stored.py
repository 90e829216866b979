"""A scenario as a run stores it: TOML text in run files, checkpoints, states and ledger
entries, written once and read back, compared key by key.

:func:`to_toml` writes a validated scenario with every default filled in, so the text alone
says what ran. Reading it back (:func:`stored_text`, :func:`stored_tables`,
:func:`stored_scenario_tables`) renames sections renamed since (``RENAMED_SECTIONS``), so an
old file reads as the new one. Two stored texts are the same scenario when no key differs
(:func:`scenario_difference`), a key one side lacks taken at its default: a version that
knows more keys stores more of them without making the older runs' scenarios another.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from typing import TYPE_CHECKING

from plaiting.scenario_sections import SECTIONS, renamed_sections

if TYPE_CHECKING:
    from plaiting.scenario import ScenarioDef


def stored_scenario_tables(text: str) -> dict:
    """The tables of a stored scenario's TOML text, old section names renamed; raises
    tomllib.TOMLDecodeError on text that is not TOML."""
    return renamed_sections(tomllib.loads(text))


def stored_text(attrs: Mapping) -> str:
    """The scenario text a run file (or checkpoint) stores, from its root attributes
    (``attrs["scenario_toml"]``, bytes or str); "" when there is none."""
    v = attrs.get("scenario_toml", "")
    return v.decode() if isinstance(v, bytes) else str(v)


def stored_tables(attrs: Mapping) -> dict:
    """The stored scenario's tables (``{"jbox": {...}, ...}``, not validated), {} when the
    file stores none or its text is not TOML. Validate with
    :func:`plaiting.scenario.validate` where the compiled definitions are needed."""
    try:
        return stored_scenario_tables(stored_text(attrs))
    except tomllib.TOMLDecodeError:
        return {}


def section_defaults(section: str) -> dict:
    """Schema defaults of a scenario section, as the stored TOML writes them."""
    model = SECTIONS.get(section)
    if model is None:
        return {}
    return {k: f.default for k, f in model.model_fields.items()
            if f.default is not None and not callable(f.default)}


def first_difference(have: dict, want: dict, defaults: dict | None = None) -> str | None:
    """The first key (sorted) whose value differs between two tables of one section; a key
    one side lacks counts as equal when the other side holds its default (a key added later
    keeps the old behaviour at its default)."""
    defaults = defaults or {}
    for k in sorted(set(have) | set(want)):
        if k not in have and k in defaults and want.get(k) == defaults[k]:
            continue
        if k not in want and k in defaults and have.get(k) == defaults[k]:
            continue
        if have.get(k) != want.get(k):
            return k
    return None


def scenario_difference(text_a: str, text_b: str) -> str | None:
    """The first ``section.key`` in which two stored scenario texts differ, with keys one
    text lacks taken at their defaults (:func:`first_difference`); None when they are the
    same scenario (one may be written by a version that knew more keys)."""
    try:
        a, b = stored_scenario_tables(text_a), stored_scenario_tables(text_b)
    except tomllib.TOMLDecodeError:
        return "(scenario text)"
    for sec in sorted(set(a) | set(b)):
        ta, tb = a.get(sec, {}), b.get(sec, {})
        if not isinstance(ta, dict) or not isinstance(tb, dict):
            if ta != tb:
                return sec
            continue
        key = first_difference(ta, tb, section_defaults(sec))
        if key is not None:
            return f"{sec}.{key}"
    return None


def to_toml(scn: ScenarioDef) -> str:
    """The validated scenario, every default filled in, as TOML text (stored in outputs);
    written by tomli-w. Absent optional values (derived at compile time) are left out."""
    import tomli_w

    def drop_none(x):
        if isinstance(x, dict):
            return {k: drop_none(v) for k, v in x.items() if v is not None}
        if isinstance(x, list | tuple):
            return [drop_none(v) for v in x]
        return x

    data = {k: drop_none(v) for k, v in scn.model_dump().items() if v is not None}
    return tomli_w.dumps(data)
