"""A run you can step from Python: ``Simulation(scenario).run(seconds)``, as HOOMD's
``sim.run(n)`` or YADE's ``O.run()``.

A :class:`Simulation` is the run loop of ``jbox run`` held open: it is built from a
scenario (a path, a dict of tables, or TOML text), starts from empty or from the scenario's
``run.start_state``, and advances by the same stages (:func:`plaiting.sim.stages.advance`),
writing frames, checkpoints and series on the same triggers into a temporary run file. So
:meth:`save` gives the run file ``jbox run`` writes for the same steps (datasets identical
bit for bit; only the wall time and the command line differ).

Between steps the current state can be read as arrays (:meth:`arrays`, :meth:`contacts`,
:meth:`wall_forces_N`), and callbacks run on triggers (:meth:`every`): every n steps or
every T seconds of simulated time. A callback may change the nip speed
(:attr:`nip_speed_m_per_s`) or the feed (:attr:`feed_speed_m_per_s`). A level or tilt
controller, if the scenario has one, sets the nip again at its next reading. What a callback
changes is not in the scenario: a run file saved after such a change records the callback's
effect in its series, not its law.

::

    sim = plaiting.Simulation("scenarios/scaled_box.toml", set={"run.sim_time_s": 4})
    sim.every(seconds=0.5, fn=lambda s: setattr(s, "nip_speed_m_per_s", 0.4))
    sim.run(4.0)
    sim.save("custom.h5")
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path

import numpy as np

from dem.guards import GuardLimits, GuardState
from dem.heap import frozen_heap
from dem.triggers import EveryInterval, EverySteps
from plaiting.errors import InputError
from plaiting.provenance import versions
from plaiting.sim import run_loop, stages, state

FREEZE_MIN_STEPS = 100  # step() blocks at least this long keep the scene out of the GC's walk


def _scenario_path(scenario, tmp: str) -> str:
    """A path for ``scenario`` (path, dict of tables, or TOML text)."""
    if isinstance(scenario, Mapping):
        import tomli_w

        p = os.path.join(tmp, "scenario.toml")
        Path(p).write_text(tomli_w.dumps(dict(scenario)))
        return p
    text = str(scenario)
    if "\n" in text or "[" in text and not os.path.exists(text):
        p = os.path.join(tmp, "scenario.toml")
        Path(p).write_text(text)
        return p
    return os.fspath(scenario)


class Simulation:
    """A steppable J-box run (see the module docstring).

    ``scenario``: a path, a dict of tables or TOML text; ``set``: overrides
    (``{"section.key": value}``); ``seed``: shorthand for ``run.seed``.
    """

    def __init__(self, scenario, set=None, *, seed: int | None = None):  # noqa: A002
        self._tmp = tempfile.mkdtemp(prefix="jbox-sim-")
        path = _scenario_path(scenario, self._tmp)
        model = run_loop.load_model(path, set, seed=seed)
        self._out = os.path.join(self._tmp, "run.h5")
        writer, scene, start, model = run_loop.open_run(model, self._out)
        self.model = model
        guards = GuardState(replace(GuardLimits(), remedies=run_loop.REMEDIES))
        self._lp = stages.make_loop_state(scene, writer, guards, start, 0.0)
        self._step = start
        self._start = start
        self._callbacks: list[tuple[Callable, Callable]] = []
        self._closed = False

    # -- time -----------------------------------------------------------------------------
    @property
    def step_index(self) -> int:
        """Outer steps done since t = 0 (a run from a state starts at the state's step)."""
        return self._step

    @property
    def time_s(self) -> float:
        return self._step * self._lp.dt

    @property
    def end_step(self) -> int:
        """The last step the scenario's ``run.sim_time_s`` allows."""
        return self._lp.n_steps

    # -- stepping -------------------------------------------------------------------------
    def step(self, n: int = 1) -> Simulation:
        """Advance ``n`` outer steps (each ``solver.dt_s``), running due callbacks."""
        if self._closed:
            raise InputError("the simulation was saved", "Simulation.step",
                             "build a new Simulation (or start one from a kept state)")
        n = int(n)
        if self._step + n > self._lp.n_steps:
            raise InputError(f"{n} steps go past run.sim_time_s", f"step {self._step} of "
                             f"{self._lp.n_steps}", "build the Simulation with a longer "
                             "run.sim_time_s")
        # a long block steps with the scene out of the garbage collector's walk (dem.heap);
        # a short one is not worth the collection that freezing starts with
        with frozen_heap() if n >= FREEZE_MIN_STEPS else contextlib.nullcontext():
            for _ in range(n):
                self._step = stages.advance(self._lp, self._step)
                for due, fn in self._callbacks:
                    if due(self._step):
                        fn(self)
        return self

    def run(self, seconds: float) -> Simulation:
        """Advance by ``seconds`` of simulated time (to the nearest step)."""
        return self.step(int(round(seconds / self._lp.dt)))

    def every(self, *, steps: int | None = None, seconds: float | None = None,
              fn: Callable[[Simulation], None]) -> None:
        """Call ``fn(sim)`` after every ``steps`` outer steps, or at every multiple of
        ``seconds`` of simulated time."""
        if (steps is None) == (seconds is None):
            raise InputError("give steps or seconds", "Simulation.every", "one of the two")
        if steps is not None:
            due = EverySteps(int(steps))
        else:
            due = EveryInterval(float(seconds), self._lp.dt, -1, self._step)
        self._callbacks.append((due, fn))

    # -- reading the state ------------------------------------------------------------------
    @property
    def scene(self):
        """The scene (world and updaters); prefer the array readers below."""
        return self._lp.scene

    def arrays(self) -> dict[str, np.ndarray]:
        """The tow now: ``seg_id`` (n,), ``position_m`` (n, 2), ``angle_rad`` (n,),
        ``velocity_m_per_s`` (n, 2), ``thickness_m`` (n,: the compressible web's now, else
        the tow's one thickness), in tow order."""
        scene = self._lp.scene
        snap = scene.world.snapshot()
        out = {k: snap[k] for k in ("seg_id", "position_m", "angle_rad", "velocity_m_per_s")}
        ids = snap["seg_id"]
        out["thickness_m"] = (scene.web.thickness_of(ids) if scene.web is not None else
                              np.full(len(ids), 2.0 * scene.model.chain.radius_m))
        return out

    def contacts(self) -> dict[str, np.ndarray]:
        """The contacts now (pairs ``a``, ``b``: segment ids, negative = wall part; point,
        normal, ``force_N`` over the last step; see :meth:`dem.world.World.contacts`)."""
        return self._lp.scene.world.contacts()

    def wall_forces_N(self) -> dict[str, np.ndarray]:
        """Force (N, (2,)) the tow puts on each wall part now, by part name."""
        from dem.wall_load import wall_forces
        from plaiting.geometry import WALL_PARTS

        con = self.contacts()
        w = wall_forces(con["a"], con["b"], con["normal"], con["force_N"], len(WALL_PARTS))
        return {part: w[i, :2] for i, part in enumerate(WALL_PARTS)}

    @property
    def n_segments(self) -> int:
        return self._lp.scene.world.n_segments()

    # -- what a callback may change ---------------------------------------------------------
    @property
    def nip_speed_m_per_s(self) -> float:
        p = self._lp.scene.puller
        return float(p.speed) if p is not None else 0.0

    @nip_speed_m_per_s.setter
    def nip_speed_m_per_s(self, v: float) -> None:
        p = self._lp.scene.puller
        if p is None:
            raise InputError("the scene has no puller", "Simulation.nip_speed_m_per_s",
                             "enable [puller]")
        p.speed = float(v)

    @property
    def feed_speed_m_per_s(self) -> float:
        f = self._lp.scene.feeder
        return float(f.speed) if f is not None else 0.0

    @feed_speed_m_per_s.setter
    def feed_speed_m_per_s(self, v: float) -> None:
        f = self._lp.scene.feeder
        if f is None:
            raise InputError("the scene has no emitter", "Simulation.feed_speed_m_per_s",
                             "enable [emitter]")
        f.speed = float(v)

    # -- the run file -------------------------------------------------------------------------
    def save(self, path: str | os.PathLike, *, force: bool = False) -> str:
        """Close the run file (``complete`` at the scenario's end, else ``interrupted`` with
        a last frame, as ``jbox run`` does when stopped) and move it to ``path``. The
        simulation cannot step after this."""
        from plaiting.outputs import check_new_output

        path = os.fspath(path)
        # what force never overrides: a directory, a device, FIFO or socket
        check_new_output(path, force=True, flag="save", run_file=False)
        if os.path.exists(path) and not force:
            raise InputError("output exists", path, "choose another name or pass force=True")
        if self._closed:
            raise InputError("the simulation was saved already", path, "save it once")
        lp = self._lp
        if self._step >= lp.n_steps:
            status, reason = "complete", ""
        else:
            status, reason = "interrupted", f"saved at step {self._step}"
            stages.write_last_frame(lp, self._step)
        run_loop.close_run(lp, self._step, status, reason)
        self._closed = True
        shutil.move(self._out, path)
        from plaiting.sim import checkpoint

        checkpoint.remove(self._out)
        return path

    def close(self) -> None:
        """Drop the temporary run file (after :meth:`save`, or instead of it)."""
        if not self._closed:
            import contextlib

            with contextlib.suppress(Exception):
                self._lp.writer.close("interrupted", "closed without saving")
            self._closed = True
        shutil.rmtree(self._tmp, ignore_errors=True)

    def __del__(self):
        import contextlib

        with contextlib.suppress(Exception):
            self.close()


__all__ = ["Simulation", "state", "versions"]
