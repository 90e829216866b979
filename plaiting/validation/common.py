"""Shared pieces of the validation cases: parameters, solver settings, result rows, ladder.

Every case is a function ``run(scn: ScenarioDef) -> dict`` returning one result row:
``case``, ``measured``, ``expected``, ``rel_error`` (or ``abs_error`` for angles), ``error``
(the one number the tolerance applies to), ``tolerance``, ``passed``, ``wall_s``, ``settings``
and a ``details`` dict. The free-form scenario sections (``[capstan]``, ``[hanging_chain]``)
are checked here against each case's documented defaults: unknown keys and wrong types are
one-line :class:`~plaiting.errors.InputError`\\ s.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from dem.world import SolverDef
from plaiting.errors import InputError, nearest
from plaiting.scenario import ScenarioDef, load
from plaiting.sim.model import resolved_substeps


def scene_path(case: str) -> Path:
    """The shipped scene ``scenes/<case>.toml`` of a case (inside the installed package)."""
    return Path(str(resources.files("plaiting.validation") / "scenes" / f"{case}.toml"))


def load_scene(case: str, overrides: list[str] | None = None) -> tuple[ScenarioDef, str]:
    """The case's shipped scene with ``--set`` overrides, and where it came from."""
    path = scene_path(case)
    return load(path, overrides or []), str(path)


def params(scn: ScenarioDef, section: str, defaults: dict[str, Any], where: str) -> dict:
    """The case's free-form section merged over ``defaults``; numbers checked positive."""
    raw = scn.case_section(section) or {}
    out = dict(defaults)
    for key, value in raw.items():
        if key not in defaults:
            raise InputError(f"unknown key '{section}.{key}'", where,
                             nearest(key, list(defaults)))
        want = type(defaults[key])
        if want is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, want) or isinstance(value, bool) != (want is bool):
            raise InputError(f"invalid value for {section}.{key} = {value!r}", where,
                             f"use a {want.__name__}")
        if want in (int, float) and value < 0:
            raise InputError(f"invalid value for {section}.{key} = {value!r}", where,
                             "use a value >= 0")
        out[key] = value
    return out


def solver_def(scn: ScenarioDef, thickness_m: float) -> SolverDef:
    """The engine's solver settings from the scenario's ``[solver]`` (BB tree broad phase:
    validation scenes are small and spread out)."""
    s = scn.solver
    return SolverDef(
        dt_s=s.dt_s,
        substeps=resolved_substeps(scn),
        iterations=s.iterations,
        collision_slop_m=s.collision_slop_fraction * thickness_m,
        collision_bias=s.collision_bias,
        damping=s.damping,
    )


def settings_of(scn: ScenarioDef) -> dict:
    s = scn.solver
    return {"dt_s": s.dt_s, "substeps": resolved_substeps(scn), "iterations": s.iterations}


def result(case: str, measured: float, expected: float, *, error: float, tolerance: float,
           wall_s: float, scn: ScenarioDef, relative: bool, details: dict,
           passed: bool | None = None) -> dict:
    """One result row; ``passed`` defaults to ``error <= tolerance``."""
    row = {
        "case": case,
        "measured": float(measured),
        "expected": float(expected),
        "rel_error" if relative else "abs_error": float(error),
        "error": float(error),
        "tolerance": float(tolerance),
        "passed": bool(error <= tolerance) if passed is None else bool(passed),
        "wall_s": float(wall_s),
        "settings": settings_of(scn),
        "details": details,
    }
    return row
