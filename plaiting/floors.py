"""The floors of the house: which module may import which, as one table.

Modules sit on numbered floors, bottom up; a module may import its own floor and those below,
never one above, so the engine (``dem``, floor 0) knows nothing of the J-box and the commands
(floor 7) may use everything. :data:`FLOORS` names each floor and the module prefixes on it;
the first matching prefix in :data:`PREFIXES` wins (so a subpackage's ``cli`` sits on the
commands' floor while the rest of the subpackage sits lower). ``tests/test_architecture.py``
checks the import graph against this table, and ``docs/layout.md`` shows it as printed by
``python -m plaiting.floors`` (a test checks the two agree, so neither can drift).
"""

from __future__ import annotations

from pathlib import Path

# floor -> (name, what it holds)
FLOORS = {
    8: ("the package", "the lazy API facade (`plaiting.run(...)`)"),
    7: ("commands", "the command lines and the API behind them; the fault drivers"),
    6: ("reports", "report pages from runs and ledgers"),
    5: ("sweeps", "sweeps, the results ledger"),
    4: ("users of runs", "recording, validation, benchmarks, export, the 1D, continuum and "
        "tow-line models, run metrics"),
    3: ("the run", "emitter, puller, controllers, model, scene, checkpoints, states, run loop"),
    2: ("analysis", "analysers: small functions over arrays"),
    1: ("definitions", "errors, scenarios, geometry and other leaves"),
    0: ("engine", "the generic 2D chain-and-wall engine"),
}

# (module prefix, floor), most specific first
PREFIXES = [
    ("plaiting", 8),
    ("plaiting.api", 7), ("plaiting.model1d.cli", 7), ("plaiting.towline.cli", 7),
    ("plaiting.continuum.cli", 7),
    ("plaiting.bench.faults", 7), ("plaiting.bench.faults_writes", 7),
    ("plaiting.bench.faults_damage", 7),
    ("plaiting.bench.fault_tools", 7),
    ("plaiting.cli", 7), ("plaiting.cli_commands", 7), ("plaiting.sweep.cli", 7),
    ("plaiting.report.cli", 7),
    ("plaiting.validation.cli", 7),
    ("plaiting.report", 6), ("plaiting.report.sweep_sources", 6),
    ("plaiting.sweep.ledger", 5), ("plaiting.sweep.entry", 5), ("plaiting.sweep.fingerprint", 5),
    ("plaiting.sweep.summary", 5), ("plaiting.sweep", 5),
    ("plaiting.recording", 4), ("plaiting.validation", 4), ("plaiting.bench", 4),
    ("plaiting.export", 4), ("plaiting.model1d", 4), ("plaiting.towline", 4),
    ("plaiting.continuum", 4), ("plaiting.metrics", 4), ("plaiting.metrics_text", 4),
    ("plaiting.sim", 3), ("plaiting.startup", 3),
    ("plaiting.analysis", 2),
    ("plaiting.errors", 1), ("plaiting.scenario", 1), ("plaiting.scenario_sections", 1),
    ("plaiting.scenario_stored", 1),
    ("plaiting.geometry", 1),
    ("plaiting.provenance", 1), ("plaiting.runlog", 1), ("plaiting.scenario_keys", 1),
    ("plaiting.jsonsafe", 1), ("plaiting.floors", 1), ("plaiting.cli_help", 1),
    ("dem", 0),
]

DEFAULT_FLOOR = 3  # a module of plaiting not listed: as the run's own


def floor_of(module: str) -> int:
    """The floor of a dotted module name (``plaiting.analysis.bed_tilt`` -> 2)."""
    for prefix, floor in PREFIXES:
        if module == prefix or (prefix != "plaiting" and module.startswith(prefix + ".")):
            return floor
    return DEFAULT_FLOOR


def _shown(prefix: str) -> str:
    """``plaiting.report`` -> `plaiting/report/`, ``plaiting.cli`` -> `plaiting/cli.py`."""
    if prefix == "plaiting":
        return "`plaiting/__init__.py`"
    parts = prefix.split(".")
    root = Path(__file__).resolve().parent.parent
    where = root.joinpath(*parts)
    return f"`{'/'.join(parts)}/`" if where.is_dir() or len(parts) == 1 else \
        f"`{'/'.join(parts)}.py`"


def markdown_table() -> str:
    """The floor table as ``docs/layout.md`` shows it (markdown, one row per floor)."""
    rows = ["| floor | holds | modules | may import |", "|---|---|---|---|"]
    for floor in sorted(FLOORS, reverse=True):
        name, holds = FLOORS[floor]
        mods = ", ".join(_shown(p) for p, f in PREFIXES if f == floor)
        below = "everything" if floor == max(FLOORS) else (
            "nothing of `plaiting`" if floor == 0 else f"floors 0-{floor - 1}")
        rows.append(f"| {floor} {name} | {holds} | {mods} | {below} |")
    return "\n".join(rows)


if __name__ == "__main__":
    print(markdown_table())
