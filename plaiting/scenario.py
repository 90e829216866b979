"""Scenario files: TOML in, a frozen, validated ScenarioDef out.

A scenario declares the parts of a scene, one TOML section each; a scene builds only the
sections present (``[jbox]``, ``[tow]``, ``[emitter]``, ``[puller]``; validation scenes add
their own, see :mod:`plaiting.validation`). ``[solver]``, ``[run]`` and ``[outputs]`` always
exist, with their defaults. The sections themselves, every field with its unit, its default
and why, are :mod:`plaiting.scenario_sections`; ranges are the plant's, widened for scaled
model boxes. This module holds what spans sections (the checks of
one section against another, :class:`ScenarioDef`) and reading files and overrides into it;
the stored text of a scenario (what a run file keeps, compared key by key) is
:mod:`plaiting.scenario_stored`.

A file may start with ``base = "other.toml"``: it is then merged over that scenario,
section by section (process variants say only what differs from the default).

Validation happens once, at load time, for the file and any ``--set section.key=value``
overrides alike: wrong types, values out of range, unknown keys (with the nearest valid name)
and impossible combinations (a tow thicker than the duct) become one-line
:class:`~plaiting.errors.InputError`\\ s. Friction values are the physical mu of a pair.

Types are strict: a float takes a number (an integer too), never a string or a boolean; an
integer takes an integer, never 10.0 or true; a boolean takes true or false. Every float
is finite. Every interval of simulated time (frames, checkpoints, sensor periods, the run
itself) is at least one step ``solver.dt_s``. A file is read only up to
:data:`MAX_FILE_BYTES`, and values echoed in messages are cut to a few dozen characters.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import ConfigDict, ValidationError, model_validator

from plaiting.errors import InputError, nearest
from plaiting.scenario_sections import (  # the sections; old pickles name them from here
    RENAMED_SECTIONS,
    SECTIONS,
    ContinuumDef,
    EmitterDef,
    JBoxDef,
    LevelControlDef,
    Model1DDef,
    OutputsDef,
    PullerDef,
    RunDef,
    SolverSettings,
    TiltFeedbackDef,
    TowDef,
    _Section,
)

MAX_FILE_BYTES = 1_000_000  # a scenario or sweep file is a few kB; refuse anything huge
MAX_STEPS = 10**10  # a run longer than this is a typo, not a plan
ECHO_CHARS = 40  # most characters of a value echoed in a message


def clip(value: Any, n: int = ECHO_CHARS) -> str:
    """``repr(value)`` cut to ``n`` characters, for messages (values can be megabytes)."""
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # an int too long to print, a deep list
        text = f"<{type(value).__name__}>"
    return text if len(text) <= n else text[: n - 3] + "..."


class ScenarioDef(_Section):
    """A whole scenario: the parts present, plus solver, run and outputs."""

    jbox: JBoxDef | None = None
    tow: TowDef | None = None
    emitter: EmitterDef | None = None
    puller: PullerDef | None = None
    tilt_feedback: TiltFeedbackDef | None = None
    model1d: Model1DDef | None = None
    continuum: ContinuumDef | None = None
    level_control: LevelControlDef | None = None
    solver: SolverSettings = SolverSettings()
    run: RunDef = RunDef()
    outputs: OutputsDef = OutputsDef()
    # validation scenes (plaiting.validation) keep their own sections as plain tables: the
    # registered CASE_SECTIONS, stored as extra fields (see case_section)
    model_config = ConfigDict(extra="allow", frozen=True)

    def __setstate__(self, state: dict) -> None:
        """A scenario pickled under an old section name (:data:`RENAMED_SECTIONS`: a
        checkpoint's or packed state's) loads under the new one."""
        fields = dict(state.get("__dict__", {}))
        if any(old in fields for old in RENAMED_SECTIONS):
            for old, new in RENAMED_SECTIONS.items():
                if old in fields:
                    fields.setdefault(new, fields.pop(old))
            # in the schema's order, as a scenario validated now holds them (its TOML too)
            order = list(type(self).model_fields)
            state = {**state, "__dict__": {k: fields[k] for k in sorted(
                fields, key=lambda k: order.index(k) if k in order else len(order))}}
            if "__pydantic_fields_set__" in state:
                state["__pydantic_fields_set__"] = {
                    RENAMED_SECTIONS.get(k, k) for k in state["__pydantic_fields_set__"]}
        super().__setstate__(state)

    def case_section(self, name: str) -> dict[str, Any] | None:
        """The free-form table ``[name]`` of a validation scene, or None when absent."""
        return (self.model_extra or {}).get(name)

    @model_validator(mode="after")
    def _consistent(self):
        self._steps_fit()
        t, j = self.tow, self.jbox
        if self.emitter is not None and (t is None):
            raise ValueError("tow|an [emitter] needs a [tow] section|add a [tow] section")
        if self.tilt_feedback is not None and self.puller is None:
            raise ValueError("tilt_feedback|[tilt_feedback] trims the puller|add a [puller] "
                             "section")
        if self.level_control is not None and (self.puller is None or self.emitter is None):
            raise ValueError("level_control|level control trims the puller against the feed "
                             "speed|add [puller] and [emitter] sections")
        if self.puller is not None and j is None:
            raise ValueError("puller|a [puller] needs a [jbox] section|add a [jbox] section")
        if t is not None:
            if t.crimp_amplitude_m > 0 and t.crimp_wavelength_m < 4 * t.segment_length_m:
                raise ValueError(
                    f"tow.crimp_wavelength_m|{t.crimp_wavelength_m} is under 4 segment "
                    f"lengths ({4 * t.segment_length_m:g} m)|use a longer wavelength or "
                    "shorter tow.segment_length_m"
                )
            if t.crimp_stiffness_N_m_per_rad is not None:
                legs = t.crimp_wavelength_m / (2 * t.segment_length_m)
                if abs(legs - round(legs)) > 1e-6 or round(legs) < 2:
                    raise ValueError(
                        f"tow.crimp_wavelength_m|{t.crimp_wavelength_m} is not an even number "
                        f"(>= 4) of segment lengths, so creases cannot sit every half "
                        f"wavelength|use a wavelength of 2 n tow.segment_length_m, n >= 2"
                    )
                if 2 * t.crimp_amplitude_m >= 0.5 * t.crimp_wavelength_m:
                    raise ValueError(
                        f"tow.crimp_amplitude_m|{t.crimp_amplitude_m} is too large for legs of "
                        f"half a wavelength|use an amplitude under a quarter wavelength"
                    )
            plastic_keys = (t.crimp_yield_torque_N_m, t.bend_yield_torque_N_m)
            if t.model == "plastic" and all(v is None for v in plastic_keys):
                raise ValueError("tow.model|'plastic' needs a yield torque|set "
                                 "tow.crimp_yield_torque_N_m or tow.bend_yield_torque_N_m")
            if t.web == "compressible":
                for key in ("web_min_thickness_m", "web_p0_Pa"):
                    if getattr(t, key) is None:
                        raise ValueError(f"tow.{key}|tow.web = 'compressible' needs it|set "
                                         f"tow.{key} (docs/tow.md says how it is measured)")
                if t.web_min_thickness_m > t.thickness_m:
                    raise ValueError(
                        f"tow.web_min_thickness_m|{t.web_min_thickness_m} exceeds the loose "
                        f"tow.thickness_m {t.thickness_m}|use a floor at most the loose "
                        "thickness")
                if t.web_update_interval_s < self.solver.dt_s:
                    raise ValueError(
                        f"tow.web_update_interval_s|{t.web_update_interval_s} is under one "
                        f"solver step ({self.solver.dt_s} s)|use at least solver.dt_s")
            if t.thickness_m > t.segment_length_m:
                raise ValueError(
                    f"tow.thickness_m|{t.thickness_m} exceeds tow.segment_length_m "
                    f"{t.segment_length_m}|use segments at least as long as the tow is thick"
                )
        if t is not None and j is not None:
            if t.thickness_m >= j.width_m / 4:
                raise ValueError(
                    f"tow.thickness_m|{t.thickness_m} m is not small against jbox.width_m "
                    f"{j.width_m} m|use a tow under a quarter of the duct width"
                )
            if t.segment_length_m > j.width_m / 2:
                raise ValueError(
                    f"tow.segment_length_m|{t.segment_length_m} m is over half of jbox.width_m "
                    f"{j.width_m} m, so a segment cannot fold in the duct|use segments at "
                    "most half the duct width"
                )
            if self.puller is not None and abs(self.puller.nip_offset_m) >= j.width_m / 2:
                raise ValueError(
                    f"puller.nip_offset_m|{self.puller.nip_offset_m} m puts the nip outside "
                    f"the outlet (half of jbox.width_m is {j.width_m / 2:g} m)|use an offset "
                    "within half the duct width")
            if self.puller is not None and self.puller.start_outlet_height_m > j.outlet_height_m:
                raise ValueError(
                    f"puller.start_outlet_height_m|{self.puller.start_outlet_height_m} is above "
                    f"the outlet walls ({j.outlet_height_m} m)|use at most jbox.outlet_height_m"
                )
            lc = self.level_control
            if lc is not None and lc.target_height_m >= j.outlet_height_m:
                raise ValueError(
                    f"level_control.target_height_m|{lc.target_height_m} is not below the "
                    f"outlet walls ({j.outlet_height_m} m)|use a lower target"
                )
        return self


    def _steps_fit(self) -> None:
        """Every interval of simulated time at least one step; a bounded number of steps."""
        dt = self.solver.dt_s
        r = self.run
        intervals = [("run.sim_time_s", r.sim_time_s), ("run.frame_interval_s",
                                                         r.frame_interval_s)]
        if r.checkpoint_interval_s > 0:
            intervals.append(("run.checkpoint_interval_s", r.checkpoint_interval_s))
        if self.tilt_feedback is not None:
            intervals.append(("tilt_feedback.sample_period_s",
                              self.tilt_feedback.sample_period_s))
        if self.level_control is not None:
            intervals.append(("level_control.sample_period_s",
                              self.level_control.sample_period_s))
        for key, v in intervals:
            if v < dt * (1 - 1e-9):
                raise ValueError(f"{key}|{v:g} s is shorter than one step (solver.dt_s = "
                                 f"{dt:g} s)|use at least one step")
        if r.sim_time_s / dt > MAX_STEPS:
            raise ValueError(f"run.sim_time_s|{r.sim_time_s:g} s is over {MAX_STEPS:.0e} "
                             f"steps of {dt:g} s|use a shorter run or a longer step")


CASE_SECTIONS: dict[str, str] = {}
"""Free-form sections of validation scenes: section name -> the case that reads it. Each case
registers its own (:func:`register_section`, called by :mod:`plaiting.validation` at import);
the case checks the table's keys itself."""


def register_section(name: str, case: str) -> None:
    """Accept ``[name]`` as a free-form table in scenario files (read by ``case``)."""
    if name in SECTIONS:
        raise ValueError(f"section '{name}' is a scenario section already")
    CASE_SECTIONS.setdefault(name, case)


def _known_sections() -> list[str]:
    return list(SECTIONS) + list(CASE_SECTIONS)


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, ValueError, RecursionError):
        return text  # not a TOML value: a string, which strict types then refuse


def apply_overrides(raw: dict, overrides: list[str], where: str = "--set") -> dict:
    """Apply ``section.key=value`` overrides (value parsed as TOML, else a string)."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in raw.items()}
    for item in overrides:
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise InputError(
                f"malformed override {clip(item)}", f"{where} {clip(item)}",
                "write it as section.key=value"
            )
        key, value = item.split("=", 1)
        section, name = key.strip().split(".", 1)
        valid = _known_sections()
        if section in RENAMED_SECTIONS:
            new = RENAMED_SECTIONS[section]
            raise InputError(f"section {section} is now {new}", f"{where} {clip(item)}",
                             f"write {new}.{name.strip()}")
        if section not in valid:
            raise InputError(f"unknown section {clip(section)}", f"{where} {clip(item)}",
                             nearest(section[:100], valid))
        out.setdefault(section, {})[name] = _parse_value(value.strip())
    return out


def _error_from_pydantic(err: ValidationError, where: str, raw: dict) -> InputError:
    e = err.errors()[0]
    loc = [str(p) for p in e["loc"]]
    if loc and loc[0] in SECTIONS:
        loc = loc[:2]  # drop the union member a value was tried against (int, literal)
    if e["type"] == "value_error":
        msg = str(e.get("ctx", {}).get("error", e["msg"]))
        parts = msg.split("|")
        if len(parts) == 3:
            return InputError(f"invalid {parts[0]}: {parts[1]}", where, parts[2])
        return InputError(msg, where, "fix the scenario")
    key = ".".join(loc)
    if e["type"] == "extra_forbidden":
        if len(loc) == 1:
            cands = _known_sections()
        else:
            model = SECTIONS.get(loc[0])
            cands = list(model.model_fields) if model else []
        return _keyed(InputError(f"unknown key {clip(key)}", where,
                                 nearest(loc[-1][:100], cands)), key)
    value = raw
    for p in loc:
        value = value.get(p) if isinstance(value, dict) else None
    model = SECTIONS.get(loc[0])
    desc = ""
    if model is not None and len(loc) > 1 and loc[1] in model.model_fields:
        desc = model.model_fields[loc[1]].description or ""
    fix = e["msg"].lower()
    if desc:
        fix += f" ({loc[-1]}: {desc})"
    return _keyed(InputError(f"invalid value for {key} = {clip(value)}", where, fix), key)


def _keyed(exc: InputError, key: str) -> InputError:
    """``exc`` marked with the ``section.key`` it is about, so :func:`load` can name the
    ``--set`` that gave the value instead of the file."""
    exc.key = key
    return exc


def validate(raw: dict, where: str) -> ScenarioDef:
    for key, value in raw.items():
        if key in SECTIONS:
            continue
        if key in RENAMED_SECTIONS:
            raise _keyed(InputError(f"section [{key}] is now [{RENAMED_SECTIONS[key]}]", where,
                                    f"rename the section (and any --set {key}.KEY) to "
                                    f"{RENAMED_SECTIONS[key]}"), f"{key}.")
        if key not in CASE_SECTIONS:
            raise InputError(f"unknown key {clip(key)}", where,
                             nearest(str(key)[:100], _known_sections()))
        if not isinstance(value, dict):
            raise InputError(f"invalid value for {key} = {clip(value)}", where,
                             "input should be a valid dictionary")
    try:
        return ScenarioDef.model_validate(raw)
    except ValidationError as err:
        raise _error_from_pydantic(err, where, raw) from None


def read_toml(p: Path, what: str) -> tuple[dict, str]:
    """A TOML file's tables and text; missing, unreadable or malformed files are one-line
    InputErrors naming ``what`` the file is (scenario, sweep)."""
    where = str(p)
    if "\0" in where:
        raise InputError(f"{what} path holds a NUL byte", where.replace("\0", "\\0"),
                         "give the path as plain text")
    try:
        with open(p, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
        if len(data) > MAX_FILE_BYTES:
            raise InputError(f"{what} file is over {MAX_FILE_BYTES / 1e6:g} MB", where,
                             f"a {what} is a few kB of TOML: check the file")
        text = data.decode("utf-8-sig")  # a byte-order mark some editors write is accepted
    except FileNotFoundError:
        raise InputError(f"{what} file not found", where, "check the path") from None
    except (OSError, ValueError) as exc:  # ValueError: undecodable, or a NUL in the path
        raise InputError(f"cannot read {what} file ({exc.__class__.__name__})", where,
                         "check the file is readable TOML text") from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {str(exc)[:80]}", where,
                         "fix the TOML syntax") from None
    except ValueError:  # an integer of thousands of digits
        raise InputError("not valid TOML: a number too long to read", where,
                         "write numbers of at most a few dozen digits") from None
    except RecursionError:
        raise InputError("not valid TOML: arrays nested too deep", where,
                         "nest arrays at most a few levels") from None


def state_is_path(value: str) -> bool:
    """Whether ``run.start_state`` names a file (else a shipped state's name)."""
    return "/" in value or "\\" in value or value.endswith(".jbxstate")


def _read_raw(p: Path, depth: int = 0) -> dict:
    """A scenario file's tables; ``base = "other.toml"`` (relative to the file) merges the
    file over another scenario, section by section, so a variant says only what differs."""
    where = str(p)
    raw, _ = read_toml(p, "scenario")
    base = raw.pop("base", None)
    run = raw.get("run")
    if isinstance(run, dict) and isinstance(run.get("start_state"), str):
        # a state file is named relative to the scenario that names it, as a base is
        if state_is_path(run["start_state"]) and "\0" not in run["start_state"]:
            run["start_state"] = str(p.parent / run["start_state"])
    if base is None:
        return raw
    if not isinstance(base, str):
        raise InputError(f"invalid base = {clip(base)}", where, "give the base scenario's path")
    if "\0" in base:  # open() would raise ValueError
        raise InputError("invalid base: the path holds a NUL byte", where,
                         "give the base scenario's path as plain text")
    if depth >= 8:
        raise InputError("base scenarios nest too deep", where, "check for a cycle of bases")
    merged = _read_raw(p.parent / base, depth + 1)
    for section, table in raw.items():
        if isinstance(table, dict) and isinstance(merged.get(section), dict):
            merged[section] = {**merged[section], **table}
        else:
            merged[section] = table
    return merged


def load(path: str | Path, overrides: list[str] | None = None) -> ScenarioDef:
    """Read, override and validate a scenario file; raises InputError on any problem."""
    p = Path(path)
    raw = _read_raw(p)
    raw = apply_overrides(raw, overrides or [])
    try:
        return validate(raw, str(p))
    except InputError as exc:  # a value a --set gave is blamed on that --set, not the file
        item = _override_of(getattr(exc, "key", None), overrides or [])
        if item is None:
            raise
        raise InputError(exc.what, f"--set {clip(item)}", exc.fix) from None


def _override_of(key: str | None, overrides: list[str]) -> str | None:
    """The last override that set ``key`` (``section.name``), or None."""
    def names(o: str) -> bool:  # "section." (a key ending in a dot) names a whole section
        name = o.split("=", 1)[0].strip()
        return name == key or (key.endswith(".") and name.startswith(key))

    hits = [o for o in overrides if key and "=" in o and names(o)]
    return hits[-1] if hits else None


def _override(key: str, value: Any) -> str:
    """``section.key=value`` with the value written as TOML."""
    if isinstance(value, str):
        import tomli_w

        return f"{key}={tomli_w.dumps({'v': value}).split('=', 1)[1].strip()}"
    if isinstance(value, bool):
        return f"{key}={'true' if value else 'false'}"
    return f"{key}={value!r}"


def overrides_from(set: Mapping[str, Any] | list[str] | None) -> list[str]:  # noqa: A002
    """``{"jbox.width_m": 0.2}`` (or ``["jbox.width_m=0.2"]``) as ``--set`` strings."""
    if set is None:
        return []
    if isinstance(set, Mapping):
        return [_override(k, v) for k, v in set.items()]
    return [str(s) for s in set]
