"""The Python API: run, analyse, load and sweep from a notebook or a script.

::

    import plaiting

    res = plaiting.run("scenarios/scaled_box.toml", out="d.h5", set={"jbox.width_m": 0.2})
    m = plaiting.analyse("d.h5")           # the keys of 'jbox analyse --json'
    m.bed_tilt["deg_mean"], m["mass_balance"]["lost_m"]
    data = plaiting.load_run("d.h5")       # numpy arrays
    fr = data.frame(-1)                    # the last frame: fr.position_m (n, 2), ...
    plaiting.sweep("scenarios/sweeps/variants.toml", out="sweep_dir", workers=2)

Each function does what the command of the same name does, with the same validation: bad
input raises :class:`plaiting.errors.InputError` (its ``line()`` is the command line's one-line
error), a run that goes unstable raises :class:`plaiting.errors.StabilityError`. Nothing
heavy is imported until a function is called, so ``import plaiting`` stays cheap.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np


def overrides_from(set: Mapping[str, Any] | list[str] | None) -> list[str]:  # noqa: A002
    """``{"jbox.width_m": 0.2}`` (or ``["jbox.width_m=0.2"]``) as ``--set`` strings."""
    from plaiting.scenario import overrides_from as _overrides_from

    return _overrides_from(set)


def load_model(scenario: str | os.PathLike, set=None, *, seed: int | None = None,  # noqa: A002
               sim_time_s: float | None = None):
    """Load, override, validate and compile a J-box scenario; returns the Model
    (:func:`plaiting.sim.run_loop.load_model`)."""
    from plaiting.sim.run_loop import load_model as _load_model

    return _load_model(scenario, set, seed=seed, sim_time_s=sim_time_s)


def run(scenario: str | os.PathLike, out: str | os.PathLike, set=None, *,  # noqa: A002
        seed: int | None = None, sim_time_s: float | None = None, force: bool = False,
        progress: bool = False):
    """Run ``scenario`` to the run file ``out``; returns a :class:`plaiting.sim.run_loop.RunResult`
    (path, status, steps, sim_time_s, wall_s, stop_reason).

    ``set``: overrides, ``{"section.key": value}``; ``seed``, ``sim_time_s``: shorthands for
    ``run.seed`` and ``run.sim_time_s``; ``force``: overwrite ``out``; ``progress``: a bar.
    (:func:`plaiting.sim.run_loop.run_file`.)
    """
    from plaiting.sim.run_loop import run_file

    return run_file(scenario, out, set, seed=seed, sim_time_s=sim_time_s, force=force,
                    progress=progress)


@dataclass(frozen=True)
class Analysis(Mapping):
    """The metrics of one run, as ``jbox analyse --json`` prints them.

    Attribute access (``m.bed_tilt``) or mapping access (``m["bed_tilt"]``); a key the
    analysis did not compute (``only=``) is None and absent from the mapping.
    :meth:`to_dict` is exactly the ``--json`` object.
    """

    mass_balance: dict | None = None
    stability: dict | None = None
    run: dict | None = None
    bed_tilt: dict | None = None
    inner_gap: dict | None = None
    scrumple: dict | None = None
    layer_order: dict | None = None
    residence: dict | None = None
    density_profile: dict | None = None
    stress: dict | None = None
    bend_displacement: dict | None = None
    pillowing: dict | None = None
    tension: dict | None = None
    level_hold: dict | None = None
    analysis_info: dict | None = None
    extra: dict = field(default_factory=dict)  # keys a newer analyser adds

    @classmethod
    def from_dict(cls, d: Mapping) -> Analysis:
        names = {f.name for f in dataclasses.fields(cls)} - {"extra"}
        return cls(**{k: v for k, v in d.items() if k in names},
                   extra={k: v for k, v in d.items() if k not in names})

    def to_dict(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
               if f.name != "extra" and getattr(self, f.name) is not None}
        out.update(self.extra)
        return out

    def __getitem__(self, key: str):
        d = self.to_dict()
        return d[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self.to_dict())

    def __len__(self) -> int:
        return len(self.to_dict())


def analyse(path: str | os.PathLike, only: list[str] | None = None, *,
            store: bool = False) -> Analysis:
    """Metrics of run file ``path`` (mass_balance, stability, run and the process
    analysers; ``only`` names a subset). The file is not changed unless ``store`` (then the
    result is written to its ``/analysis`` group, as ``jbox analyse --store`` does)."""
    from plaiting.metrics import analyse_run

    res = analyse_run(os.fspath(path), only, trim=True)
    if store:
        from plaiting.analysis.process import write_analysis

        write_analysis(os.fspath(path), res)
    return Analysis.from_dict(res)


@dataclass(frozen=True)
class Frame:
    """One stored frame: ``n`` segments, views into the run's arrays."""

    index: int
    time_s: float
    step: int
    seg_id: np.ndarray  # (n,) int32, tow order, ascending
    position_m: np.ndarray  # (n, 2) float32, segment centres
    angle_rad: np.ndarray  # (n,) float32, segment axis angle
    velocity_m_per_s: np.ndarray  # (n, 2) float32
    thickness_m: np.ndarray  # (n,) segment thickness (constant for a rigid web)


@dataclass(frozen=True)
class RunData:
    """A whole run file in memory as numpy arrays (see :mod:`dem.io.runfile` for the layout).

    Frames are ragged: frame ``f``'s rows of ``seg_id``, ``position_m``, ``angle_rad`` and
    ``velocity_m_per_s`` (and ``thickness_m``) are ``start[f] : start[f] + count[f]``;
    :meth:`frame` slices them.
    ``tow``: per segment (S,) arrays (laid_time_s, arc_length_m, pulled_time_s,
    rest_angle_rad); ``series``: per step (T,) arrays; ``walls``: {part: (K, 2) polyline};
    ``geometry``, ``tow_attrs``: scalars; ``scenario``: the stored scenario as a dict.
    """

    path: str
    status: str
    seed: int
    versions: dict
    scenario: dict
    geometry: dict
    tow_attrs: dict
    walls: dict[str, np.ndarray]
    time_s: np.ndarray
    step: np.ndarray
    start: np.ndarray
    count: np.ndarray
    seg_id: np.ndarray
    position_m: np.ndarray
    angle_rad: np.ndarray
    velocity_m_per_s: np.ndarray
    tow: dict[str, np.ndarray]
    series: dict[str, np.ndarray]
    frame_stats: dict[str, np.ndarray]
    thickness_m: np.ndarray  # (M,) per row: recorded (compressible web) or /tow thickness

    @property
    def n_frames(self) -> int:
        return len(self.time_s)

    def frame(self, index: int) -> Frame:
        """Frame ``index`` (negative counts from the end) as views, no copy."""
        i = range(self.n_frames)[index]
        s, n = int(self.start[i]), int(self.count[i])
        return Frame(i, float(self.time_s[i]), int(self.step[i]), self.seg_id[s : s + n],
                     self.position_m[s : s + n], self.angle_rad[s : s + n],
                     self.velocity_m_per_s[s : s + n], self.thickness_m[s : s + n])

    def frames(self) -> Iterator[Frame]:
        for i in range(self.n_frames):
            yield self.frame(i)


def load_run(path: str | os.PathLike) -> RunData:
    """Read run file ``path`` (or a killed run's ``path.partial``) into a :class:`RunData`."""
    import json

    from dem.io.reader import RunFileError, open_run, resolve
    from dem.io.runfile import FRAME_STATS
    from plaiting.errors import InputError
    from plaiting.scenario_stored import stored_tables

    p = resolve(os.fspath(path))
    try:  # the one checked reader (layout, index, checksums)
        f = open_run(p)
    except RunFileError as exc:
        raise InputError(f"{p} is not a readable jbox run file ({exc.what})", "", exc.fix
                         ) from None
    with f:
        def attr(name, default=""):
            v = f.attrs.get(name, default)
            return v.decode() if isinstance(v, bytes) else v

        fr = f["frames"]
        return RunData(
            path=p, status=str(attr("status")), seed=int(attr("seed", -1)),
            versions=json.loads(attr("versions", "{}") or "{}"),
            scenario=stored_tables(f.attrs),
            geometry={k: v.item() if hasattr(v, "item") else v
                      for k, v in f["geometry"].attrs.items()} if "geometry" in f else {},
            tow_attrs={k: v.item() if hasattr(v, "item") else v
                       for k, v in f["tow"].attrs.items()} if "tow" in f else {},
            walls={k: ds[:] for k, ds in f["geometry/walls"].items()}
            if "geometry/walls" in f else {},
            time_s=fr["time_s"][:], step=fr["step"][:], start=fr["start"][:],
            count=fr["count"][:], seg_id=fr["seg_id"][:], position_m=fr["position_m"][:],
            angle_rad=fr["angle_rad"][:], velocity_m_per_s=fr["velocity_m_per_s"][:],
            tow={k: ds[:] for k, ds in f["tow"].items()} if "tow" in f else {},
            series={k: ds[:] for k, ds in f["series"].items()} if "series" in f else {},
            frame_stats={k: fr[k][:] for k in FRAME_STATS if k in fr},
            # older files and rigid webs: every segment the tow's one thickness
            thickness_m=fr["thickness_m"][:] if "thickness_m" in fr else np.full(
                fr["seg_id"].shape[0], float(f["tow"].attrs.get("thickness_m", np.nan)),
                dtype=np.float32),
        )


def sweep(sweep_file: str | os.PathLike, out: str | os.PathLike, *, workers: int | None = None,
          scheduler: str | None = None, progress: bool = False,
          ledger: str | os.PathLike | None = None, redo_changed: bool = False,
          keep_stale: bool = False):
    """Run a sweep file into folder ``out`` (see ``jbox sweep --help``; ``ledger``,
    ``redo_changed``, ``keep_stale`` as its ``--ledger``, ``--redo-changed``,
    ``--keep-stale``); returns a :class:`plaiting.sweep.runner.SweepResult` whose ``rows``
    are the summary table's rows."""
    from plaiting.sweep.plan import load_sweep
    from plaiting.sweep.runner import run_sweep

    plan = load_sweep(sweep_file)
    return run_sweep(plan, out, workers=workers, scheduler=scheduler, progress=progress,
                     ledger=ledger, redo_changed=redo_changed, keep_stale=keep_stale)


__all__ = ["run", "analyse", "load_run", "sweep", "load_model", "Analysis", "RunData",
           "Frame", "overrides_from"]
