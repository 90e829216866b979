"""Validation cases: small scenes checked against analytic results (issue 3).

Each case lives in its own module with ``run(scn, where) -> dict`` and a scenario under
``scenarios/validation/<case>.toml``. :func:`run_case` loads that scenario (with ``--set``
overrides) and runs it; :mod:`plaiting.validation.ladder` reruns a case at several solver
settings; :mod:`plaiting.validation.cli` is the ``jbox validate`` command.
"""

from __future__ import annotations

from pathlib import Path

from plaiting.errors import InputError, nearest

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "scenarios" / "validation"
CASES = ("capstan", "hanging_chain", "janssen", "deep_column", "laying", "mass_balance")


def case_module(name: str):
    if name == "capstan":
        from plaiting.validation import capstan as mod
    elif name == "hanging_chain":
        from plaiting.validation import hanging_chain as mod
    elif name == "janssen":
        from plaiting.validation import janssen as mod
    elif name == "deep_column":
        from plaiting.validation import deep_column as mod
    elif name == "laying":
        from plaiting.validation import laying as mod
    elif name == "mass_balance":
        from plaiting.validation import mass_balance as mod
    else:
        raise InputError(f"unknown validation case '{name}'", "jbox validate",
                         nearest(name, list(CASES)))
    return mod


def scenario_path(name: str) -> Path:
    case_module(name)
    return SCENARIO_DIR / f"{name}.toml"


def run_case(name: str, overrides: list[str] | None = None) -> dict:
    """Load ``scenarios/validation/<name>.toml`` with overrides and run the case."""
    from plaiting.scenario import load

    mod = case_module(name)
    path = scenario_path(name)
    scn = load(path, overrides or [])
    return mod.run(scn, where=str(path))
