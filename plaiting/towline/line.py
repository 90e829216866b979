"""Line files: the tow line from the J-box exit to the take-up nip, TOML in, a frozen LineDef out.

A line file has ``[band]`` (the tow's mass per metre and its modulus law), ``[exit]`` (the
point where the band leaves the outlet bed and the tension it leaves with), one
``[[support]]`` table per guide, roller or intermediate nip in order along the line, and
``[nip]`` (the take-up nip: position and speed). Optional: ``[from_run]`` (how a DEM run's
pull-off force becomes the exit tension), ``[solver]`` (ODE and root tolerances). Positions in
metres, x to the right (the direction the tow travels), y up. ``wrap`` says which way the band
turns over a support: "cw" (clockwise: over the top of a support when travelling right) or
"ccw" (under it).

Validated once at load time with pydantic, like the scenarios: unknown keys, wrong types and
values out of range are one-line :class:`~plaiting.errors.InputError`\\ s naming the file, the
key and the value (exit 2).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from dem.constants import STANDARD_GRAVITY_M_PER_S2
from plaiting.errors import InputError, nearest
from plaiting.scenario import read_toml


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class BandDef(_Section):
    """The tow band as a 1D elastic line."""

    mass_per_m_kg: float = Field(0.33, gt=0, le=10.0, description="unstretched mass per metre "
                                 "m0 (wet tow 0.33 kg/m)")
    modulus_N: float = Field(1000.0, gt=0, le=1e12, description="E0: force per unit strain "
                             "of the unstretched band (N)")
    modulus_exponent: float = Field(0.0, ge=-1.0, le=10.0, description="n in E(rho) = "
                                    "rho^-n; 0 is Hooke's law in strain")


class ExitDef(_Section):
    """Where the band leaves the outlet bed, and its tension there."""

    x_m: float = Field(0.0, description="exit point x (m)")
    y_m: float = Field(0.0, description="exit point y (m)")
    tension_N: float = Field(20.0, gt=0, le=1e7, description="pull-off tension at the exit (N)")


class SupportDef(_Section):
    """One guide, roller or intermediate nip, treated as a point (radius << span)."""

    name: str = Field(..., min_length=1, description="label, e.g. G")
    kind: Literal["guide", "roller", "nip"] = Field(..., description="guide (fixed), roller "
                                                    "(free) or nip (driven)")
    x_m: float = Field(..., description="support centre x (m)")
    y_m: float = Field(..., description="support centre y (m)")
    wrap: Literal["cw", "ccw"] = Field(..., description="turn of the band: cw over, ccw under")
    friction: float = Field(0.3, ge=0, le=3.0, description="band-support friction mu")
    speed_m_per_min: float | None = Field(None, gt=0, le=1000.0, description="surface "
                                          "speed (nip only)")
    vibration_amplitude_m: float = Field(0.0, ge=0, le=1.0, description="guide vibrated "
                                         "along the normal to the band: amplitude (m)")
    vibration_frequency_hz: float = Field(0.0, ge=0, le=1e4, description="vibration frequency")

    @model_validator(mode="after")
    def _nip_speed(self):
        if self.kind == "nip" and self.speed_m_per_min is None:
            raise ValueError(f"support {self.name}|a nip needs speed_m_per_min|add it")
        if self.kind != "nip" and self.speed_m_per_min is not None:
            raise ValueError(f"support {self.name}|only a nip has a speed|remove "
                             "speed_m_per_min or make it kind = \"nip\"")
        if self.vibration_amplitude_m > 0 and self.kind != "guide":
            raise ValueError(f"support {self.name}|only a guide can be vibrated|set "
                             "vibration_amplitude_m = 0")
        return self


class NipDef(_Section):
    """The take-up nip (B): the end of the line, gripping the band at its surface speed."""

    name: str = Field("B", min_length=1, description="label")
    x_m: float = Field(..., description="nip x (m)")
    y_m: float = Field(..., description="nip y (m)")
    speed_m_per_min: float = Field(50.0, gt=0, le=1000.0, description="take-up speed "
                                   "(plant 10-100 m/min)")


class FromRunDef(_Section):
    """How a DEM run's pull-off force series becomes the exit tension: T_j = base + scale F."""

    force_scale: float = Field(1.0, gt=0, le=1e4, description="plant force per model force")
    base_tension_N: float = Field(0.0, ge=0, le=1e7, description="tension added at the exit")
    slit_window_s: float = Field(10.0, gt=0, le=1e5, description="the other half of the web "
                                 "carries the running mean over this window")
    bin_s: float = Field(2.0, gt=0, le=1e4, description="the force series is averaged over "
                         "bins of this length (s) before the line is solved for each: long "
                         "enough that the sag can follow (see stored_length_rate)")


class LineSolverDef(_Section):
    """Tolerances of the shooting method."""

    rtol: float = Field(1e-9, gt=0, le=1e-2, description="solve_ivp relative tolerance")
    xtol: float = Field(1e-11, gt=0, le=1e-3, description="root finder tolerance")


class LineDef(_Section):
    """A whole line file, validated."""

    band: BandDef = BandDef()
    exit: ExitDef = ExitDef()
    support: tuple[SupportDef, ...] = ()
    nip: NipDef
    from_run: FromRunDef = FromRunDef()
    solver: LineSolverDef = LineSolverDef()
    gravity_m_per_s2: float = Field(STANDARD_GRAVITY_M_PER_S2, ge=0, le=100.0,
                                    description="gravity (0: none)")

    @model_validator(mode="after")
    def _distinct_points(self):
        pts = [(self.exit.x_m, self.exit.y_m)] + [(s.x_m, s.y_m) for s in self.support]
        pts.append((self.nip.x_m, self.nip.y_m))
        for i in range(len(pts) - 1):
            if abs(pts[i][0] - pts[i + 1][0]) + abs(pts[i][1] - pts[i + 1][1]) < 1e-6:
                raise ValueError(f"support positions|points {i} and {i + 1} along the line "
                                 "coincide|move one of them")
        names = [s.name for s in self.support] + [self.nip.name]
        if len(set(names)) != len(names):
            raise ValueError("names|two supports share a name|give each its own name")
        return self


SECTIONS = {"band": BandDef, "exit": ExitDef, "support": SupportDef, "nip": NipDef,
            "from_run": FromRunDef, "solver": LineSolverDef}


def _error(err: ValidationError, where: str, raw: dict) -> InputError:
    e = err.errors()[0]
    loc = [str(p) for p in e["loc"]]
    if e["type"] == "value_error":
        parts = str(e.get("ctx", {}).get("error", e["msg"])).split("|")
        if len(parts) == 3:
            return InputError(f"invalid {parts[0]}: {parts[1]}", where, parts[2])
        return InputError(parts[0], where, "fix the line file")
    key = ".".join(loc)
    if e["type"] == "extra_forbidden":
        model = SECTIONS.get(loc[0]) if len(loc) > 1 else None
        cands = list(model.model_fields) if model else list(LineDef.model_fields)
        return InputError(f"unknown key '{key}'", where, nearest(loc[-1], cands))
    if e["type"] == "missing":
        return InputError(f"missing key '{key}'", where, "add it")
    value = raw
    for p in loc:
        if isinstance(value, dict):
            value = value.get(p)
        elif isinstance(value, list) and p.isdigit() and int(p) < len(value):
            value = value[int(p)]
        else:
            value = None
    model = SECTIONS.get(loc[0])
    desc = ""
    if model is not None and loc[-1] in model.model_fields:
        desc = model.model_fields[loc[-1]].description or ""
    fix = e["msg"].lower() + (f" ({loc[-1]}: {desc})" if desc else "")
    return InputError(f"invalid value for {key} = {value!r}", where, fix)


def validate_line(raw: dict, where: str) -> LineDef:
    try:
        return LineDef.model_validate(raw)
    except ValidationError as err:
        raise _error(err, where, raw) from None


def load_line(path: str | Path) -> LineDef:
    """Read and validate a line file; raises InputError on any problem."""
    raw, _ = read_toml(Path(path), "line")
    return validate_line(raw, str(path))
