"""Sweep files: a base scenario, the parameters to vary, the seeds, the analyses to collect.

A sweep file is TOML with one ``[sweep]`` table::

    [sweep]
    base = "../scaled_box.toml"     # scenario file, relative to this sweep file
    seeds = 3                    # N (seeds 1..N) or an explicit list [1, 7, 9]
    mode = "grid"                # "grid": every combination; "list": the i-th values together
    analyses = ["bed_tilt", "inner_gap", "residence"]   # process analysers to run per run

    [sweep.parameters]           # any scenario key, "section.key" = [values ...]
    "puller.speed_m_per_min" = [27.0, 30.0, 33.0]
    "emitter.period_s" = [4.0, 5.4]

    [sweep.set]                  # fixed overrides applied to every run (optional)
    "run.sim_time_s" = 60.0

In list mode ``names`` (optional) gives each setting (the i-th values of every parameter) a
name the reports use instead of its parameter values, e.g. ``names = ["baseline",
"inside-biased"]``.

``ledger`` (optional, relative to the sweep file) names the results ledger, the folder of one
small entry per finished run meant to be committed (:mod:`plaiting.sweep.ledger`); without it
the ledger is ``OUT/ledger``.

Validation happens in two stages, both before any run starts: the sweep table itself
(pydantic, unknown keys rejected with the nearest valid name), then every run's scenario
(base + ``[sweep.set]`` + its parameter values + ``run.seed``) through
:func:`plaiting.scenario.load` and :func:`plaiting.sim.model.compile_model`, so a value out of
range or an unstable step is one :class:`~plaiting.errors.InputError` naming the sweep file,
the parameter and its value. Each run's validated scenario, as its run file will store it,
gives the run's ``scenario_sha256`` and, for a run started from a packed state, the state
file's ``start_state_sha256``: what the ledger matches runs by. ``mass_balance``,
``stability`` and ``run`` are always collected.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import math
import os
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from plaiting.analysis.run_metrics import ALWAYS
from plaiting.errors import InputError, nearest
from plaiting.scenario import clip, read_toml

DEFAULT_ANALYSES = ["bed_tilt", "inner_gap", "residence", "layer_order", "density_profile"]
MAX_RUNS = 100_000  # a sweep of more runs is a typo, not a plan
MAX_NAME = 150  # longest run-file stem before the parameters are replaced by a hash
MAX_SETTING_NAME = 60  # longest name of a list-mode setting (sweep.names)


class SweepDef(BaseModel):
    """The ``[sweep]`` table (see the module docstring)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    base: str = Field(description="base scenario file, relative to the sweep file")
    seeds: int | list[int] = Field(1, description="number of seeds (1..N) or a list of seeds")
    mode: Literal["grid", "list"] = Field("grid", description="grid: every combination of "
                                          "the parameter values; list: the i-th values of "
                                          "every parameter together")
    parameters: dict[str, list[Any]] = Field(default_factory=dict, description="scenario key "
                                             "'section.key' -> list of values")
    analyses: list[str] = Field(default_factory=lambda: list(DEFAULT_ANALYSES),
                                description="process analysers collected per run")
    set: dict[str, Any] = Field(default_factory=dict, description="fixed overrides for "
                                "every run, 'section.key' -> value")
    ledger: str | None = Field(None, description="results ledger folder, relative to the "
                               "sweep file (default: OUT/ledger)")
    names: list[str] | None = Field(None, description="list mode: a name per setting (the "
                                    "i-th values), for the reports")

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v):
        if isinstance(v, int):
            if v < 1 or v > MAX_RUNS:
                raise ValueError(f"the number of seeds must be 1 to {MAX_RUNS}")
        else:
            if not v:
                raise ValueError("the seed list is empty")
            if any(s < 0 for s in v) or len(set(v)) != len(v):
                raise ValueError("seeds must be distinct and >= 0")
        return v

    @field_validator("parameters")
    @classmethod
    def _params(cls, v):
        for key, values in v.items():
            if "." not in key:
                raise ValueError(f"parameter '{key}' is not 'section.key'")
            if not values:
                raise ValueError(f"parameter '{key}' has no values")
            if any(isinstance(x, dict | list) for x in values):
                raise ValueError(f"parameter '{key}': values must be scalars")
        return v

    @field_validator("names")
    @classmethod
    def _names(cls, v):
        if v is not None:
            if any(not n.strip() or len(n) > MAX_SETTING_NAME for n in v):
                raise ValueError(f"each name must be 1 to {MAX_SETTING_NAME} characters")
            if len(set(v)) != len(v):
                raise ValueError("the names must differ")
        return v

    @property
    def seed_list(self) -> list[int]:
        return list(range(1, self.seeds + 1)) if isinstance(self.seeds, int) else list(self.seeds)


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: its parameter values, seed, overrides and file name."""

    index: int
    params: dict[str, Any]
    seed: int
    overrides: tuple[str, ...]
    name: str  # file stem, safe on every file system
    scenario_sha256: str = ""  # of its validated scenario's text ('' until validated)
    start_state_sha256: str = ""  # of the packed state it starts from ('' for none)
    scenario_toml: str = ""  # its validated scenario's text ('' until validated)


@dataclass
class SweepPlan:
    """A validated sweep: the definition, where it came from, and every run."""

    path: Path
    base: Path
    sweep: SweepDef
    text: str
    runs: list[RunSpec] = field(default_factory=list)

    @property
    def param_keys(self) -> list[str]:
        return list(self.sweep.parameters)

    @property
    def ledger(self) -> Path | None:
        """The ledger folder the sweep file names (None: the default, ``OUT/ledger``)."""
        return (self.path.parent / self.sweep.ledger).resolve() if self.sweep.ledger else None


def _toml_literal(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(v)


def safe_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_") or "x"


def short_labels(keys: list[str]) -> dict[str, str]:
    """A label per swept key for file names: the key without its section
    (``emitter.period_s`` -> ``period_s``), the whole key where two would share one."""
    last = [k.rsplit(".", 1)[-1] for k in keys]
    return {k: (lab if last.count(lab) == 1 else k) for k, lab in zip(keys, last, strict=True)}


def _value_text(v: Any) -> str:
    if isinstance(v, float):
        return safe_name(f"{v:g}")
    return safe_name(str(v))


def _params_hash(params: dict[str, Any]) -> str:
    return hashlib.sha1(repr(sorted(params.items())).encode()).hexdigest()[:8]


def run_name(params: dict[str, Any], seed: int, labels: dict[str, str] | None = None) -> str:
    """File stem of a run from the values that vary and the seed, readable by a person:
    ``speed_m_per_min-33__period_s-8.1__seed-2`` (``labels``: the key names to use, default
    :func:`short_labels`). Too long a stem is cut and ends in a short hash of the values."""
    labels = labels or short_labels(list(params))
    parts = [f"{labels[k]}-{_value_text(v)}" for k, v in params.items()]
    stem = "__".join(parts + [f"seed-{seed}"])
    if len(stem) > MAX_NAME:
        tail = f"__{_params_hash(params)}__seed-{seed}"
        stem = "__".join(parts)[: MAX_NAME - len(tail)].rstrip("_-.") + tail
    return stem


def _pydantic_error(err: ValidationError, where: str) -> InputError:
    e = err.errors()[0]
    loc = [str(p) for p in e["loc"]]
    key = "sweep." + ".".join(loc) if loc else "sweep"
    if e["type"] == "extra_forbidden":
        return InputError(f"unknown key '{key}'", where,
                          nearest(loc[-1], list(SweepDef.model_fields)))
    if e["type"] == "missing":
        desc = SweepDef.model_fields[loc[0]].description if loc[0] in SweepDef.model_fields \
            else ""
        return InputError(f"missing key '{key}'", where, f"add it ({desc})")
    msg = e["msg"].removeprefix("Value error, ")
    desc = SweepDef.model_fields[loc[0]].description if loc and loc[0] in SweepDef.model_fields \
        else ""
    return InputError(f"invalid value for {key}", where, msg + (f" ({desc})" if desc else ""))


def _combinations(sw: SweepDef, where: str) -> list[dict[str, Any]]:
    keys = list(sw.parameters)
    if not keys:
        return [{}]
    if sw.mode == "grid":
        n = math.prod(len(v) for v in sw.parameters.values()) * len(sw.seed_list)
        if n > MAX_RUNS:
            raise InputError(f"the sweep has {n:.3g} runs", f"{where}, sweep.parameters",
                             f"sweep at most {MAX_RUNS} runs (parameter values x seeds)")
        return [dict(zip(keys, vals, strict=True))
                for vals in itertools.product(*(sw.parameters[k] for k in keys))]
    lengths = {k: len(v) for k, v in sw.parameters.items()}
    if len(set(lengths.values())) != 1:
        raise InputError("list mode needs parameter lists of one length", f"{where}, "
                         f"sweep.parameters {lengths}",
                         "give every parameter the same number of values, or use mode = 'grid'")
    n = next(iter(lengths.values()))
    if sw.names is not None and len(sw.names) != n:
        raise InputError(f"sweep.names has {len(sw.names)} names for {n} settings", where,
                         "give one name per setting (the i-th values of the parameters)")
    return [{k: sw.parameters[k][i] for k in keys} for i in range(n)]


def load_sweep(path: str | Path, validate_runs: bool = True) -> SweepPlan:
    """Read and validate a sweep file and every run it makes; raises InputError.

    ``validate_runs``: also load and compile every run's scenario (the default; cheap).
    """
    from plaiting.analysis.process import ANALYSERS

    p = Path(path)
    where = str(p)
    raw, text = read_toml(p, "sweep")
    extra = [k for k in raw if k != "sweep"]
    if "sweep" not in raw:
        raise InputError("no [sweep] table", where, "put the sweep keys under [sweep]")
    if extra:
        raise InputError(f"unknown table '{extra[0]}'", where,
                         "a sweep file has one [sweep] table (with [sweep.parameters] and "
                         "[sweep.set] inside it)")
    try:
        sw = SweepDef.model_validate(raw["sweep"])
    except ValidationError as err:
        raise _pydantic_error(err, where) from None
    bad = [a for a in sw.analyses if a not in ANALYSERS and a not in ALWAYS]
    if bad:
        raise InputError(f"unknown analyser '{bad[0]}'", f"{where}, sweep.analyses",
                         nearest(bad[0], list(ANALYSERS)))
    base = (p.parent / sw.base).resolve()
    if not base.is_file():
        raise InputError("base scenario not found", f"{where}, sweep.base = {sw.base!r}",
                         f"give a scenario path relative to the sweep file ({base})")
    fixed = [f"{k}={_toml_literal(v)}" for k, v in sw.set.items()]
    clash = set(sw.set) & set(sw.parameters)
    if clash:
        raise InputError(f"key '{sorted(clash)[0]}' is both swept and fixed", where,
                         "remove it from [sweep.set] or from [sweep.parameters]")
    if sw.names is not None and (sw.mode != "list" or not sw.parameters):
        raise InputError("sweep.names names the settings of a list sweep", where,
                         "use mode = 'list' with parameters, or leave sweep.names out")
    if "run.seed" in sw.parameters or "run.seed" in sw.set:
        raise InputError("run.seed is set by the sweep", where, "use sweep.seeds instead")
    plan = SweepPlan(p, base, sw, text)
    labels = short_labels(list(sw.parameters))
    todo = [(combo, seed) for combo in _combinations(sw, where) for seed in sw.seed_list]
    names = [run_name(c, seed, labels) for c, seed in todo]
    # values that read the same (0.1 and 0.10000001) get a short hash of their values
    names = [n if names.count(n) == 1 else n.replace("__seed-", f"__{_params_hash(c)}__seed-")
             for n, (c, _) in zip(names, todo, strict=True)]
    seen: dict[str, int] = {}
    for (combo, seed), name in zip(todo, names, strict=True):
        ov = tuple(fixed + [f"{k}={_toml_literal(v)}" for k, v in combo.items()]
                   + [f"run.seed={seed}"])
        if name in seen:
            raise InputError(f"two runs share the file name '{name}'", where,
                             "remove the repeated parameter value")
        seen[name] = len(plan.runs)
        plan.runs.append(RunSpec(len(plan.runs), combo, seed, ov, name))
    if validate_runs:
        plan.runs = [with_identity(spec, validate_run(plan, spec)) for spec in plan.runs]
    return plan


def planned_digest(model) -> str:
    """SHA-256 of the scenario text a run of ``model`` stores (its run file's
    ``scenario_toml``)."""
    from plaiting.scenario_stored import to_toml
    from plaiting.sweep.entry import scenario_digest

    return scenario_digest(to_toml(model.scenario))


@functools.cache
def _state_sha256(path: str, mtime_ns: int, size: int) -> str:
    from plaiting.sim.state import file_sha256

    return file_sha256(path)


def start_state_digest(model) -> str:
    """SHA-256 of the packed state a run of ``model`` starts from ('' when it starts empty):
    the scenario names the state, this says which bytes (a state rewritten under the same
    name is another start). Read once per file and change."""
    name = model.run.start_state
    if not name:
        return ""
    from plaiting.sim.state import resolve

    p = resolve(name)
    st = os.stat(p)
    return _state_sha256(p, st.st_mtime_ns, st.st_size)


def with_identity(spec: RunSpec, model) -> RunSpec:
    """``spec`` with the digests that identify its run (scenario text and start state)."""
    from plaiting.scenario_stored import to_toml

    return replace(spec, scenario_sha256=planned_digest(model),
                   start_state_sha256=start_state_digest(model),
                   scenario_toml=to_toml(model.scenario))


def validate_run(plan: SweepPlan, spec: RunSpec):
    """Load and compile one run's scenario; InputError names the sweep, the values, the fix."""
    from plaiting.scenario import load
    from plaiting.sim.model import compile_model

    label = ", ".join(f"{k} = {clip(v)}" for k, v in spec.params.items()) or "no parameters"
    try:
        scn = load(plan.base, list(spec.overrides))
        if scn.tow is None or scn.emitter is None:
            raise InputError("a run needs [tow] and [emitter] sections", str(plan.base),
                             "use a J-box scenario as sweep.base")
        return compile_model(scn)
    except InputError as exc:
        raise InputError(exc.what, f"{plan.path}, run {label}, seed {spec.seed}; "
                         f"{exc.where}", exc.fix) from None


def setting_names(plan: SweepPlan) -> list[dict]:
    """[{"name", "params"}] per named setting of a list sweep (``sweep.names``); [] when the
    sweep names none."""
    sw = plan.sweep
    if sw.names is None or sw.mode != "list":
        return []
    return [{"name": n, "params": {k: v[i] for k, v in sw.parameters.items()}}
            for i, n in enumerate(sw.names)]


__all__ = ["SweepDef", "RunSpec", "SweepPlan", "load_sweep", "validate_run", "run_name",
           "setting_names",
           "planned_digest", "start_state_digest", "with_identity",
           "ALWAYS", "DEFAULT_ANALYSES"]
