"""The run: everything that makes and steps one J-box simulation, on one floor.

- :mod:`~plaiting.sim.model`: a validated scenario compiled once into immutable definitions
  (geometry, chain, arm, puller, solver, controllers);
- :mod:`~plaiting.sim.scene`: the mutable state built from a model (the world, feeder, puller,
  controllers, tow records);
- :mod:`~plaiting.sim.emitter`, :mod:`~plaiting.sim.puller`, :mod:`~plaiting.sim.level`,
  :mod:`~plaiting.sim.tilt_feedback`: the plaiting arm, the nip, level control and tilt feedback;
- :mod:`~plaiting.sim.run_loop`: a run from open to close, the one loop every run goes
  through; :mod:`~plaiting.sim.stages` its stages (feed, control, pull, step, energy,
  guards, series, frames, checkpoints) and :mod:`~plaiting.sim.frame_write` what a frame
  writes; with
  :mod:`~plaiting.sim.checkpoint` (resume) and :mod:`~plaiting.sim.state` (packed states,
  forks) and :mod:`~plaiting.sim.run_size` (the run file's size before the first step);
- :mod:`~plaiting.sim.simulation`: :class:`Simulation`, a run stepped from Python.

Floor 3 of :mod:`plaiting.floors`: it may use the engine (``dem``), the definitions and the
analysers, never the commands, sweeps or reports.
"""
