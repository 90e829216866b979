"""What a run says while it runs: standard :mod:`logging`, a periodic status line, a bar.

All messages go through the ``jbox`` logger, so a batch job, ``nohup`` or a Dask worker gets
them like any Python library's. :func:`configure` (called by the command line) sends them to
stderr (warnings only with ``-q``, debug with ``-v``) and, with ``--log FILE``, to a file with
timestamps.

:class:`RunMonitor` follows a run. Every ``status_every_s`` seconds of wall time it logs one
status line, like a thermo line of an MD code::

    t = 12.5/60.0 s (21 %), 3210 segments, 850 steps/s, ETA 1 min 02 s, worst guard
    overlap at 31 % of its limit

On a terminal the progress bar shows the same (sim time, segments, steps/s, ETA) and the
status lines go only to the log file. The loop asks :meth:`RunMonitor.due` after every step;
it reads the wall clock only every ``check_steps`` steps, so the status lines follow wall time
(not the frames, which may be minutes of wall time apart) at no cost to the step. Nothing the
monitor does reaches the run file. Throughput, and so the ETA, is measured over the
recent window (``window_s`` of wall time): a run slows as the box fills, so a rate taken
over the first steps would promise far too early an end.
"""

from __future__ import annotations

import logging
import shutil
import sys
import time
from collections import deque

log = logging.getLogger("jbox")

STATUS_EVERY_S = 30.0  # wall seconds between status lines
CHECK_STEPS = 50  # steps between looks at the wall clock (a look costs about a microsecond)
BAR_EVERY_S = 0.5  # wall seconds between progress-bar updates between frames
WINDOW_S = 20.0  # wall seconds of recent throughput behind the ETA
_FMT_FILE = "%(asctime)s %(levelname)s %(name)s: %(message)s"


class _NotFileOnly(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return not getattr(record, "file_only", False)


def configure(verbose: int = 0, quiet: bool = False, log_file: str | None = None) -> None:
    """Set up the ``jbox`` logger for the command line (idempotent: handlers are replaced).

    stderr gets WARNING and up with ``quiet``, INFO by default, DEBUG with ``verbose``;
    ``log_file`` gets everything from INFO (DEBUG with ``verbose``), timestamped.
    """
    for h in list(log.handlers):
        if getattr(h, "_jbox", False):
            log.removeHandler(h)
            h.close()
    level = logging.DEBUG if verbose else logging.INFO
    err = logging.StreamHandler(sys.stderr)
    err.setLevel(logging.WARNING if quiet else level)
    err.setFormatter(logging.Formatter("%(message)s"))
    err.addFilter(_NotFileOnly())
    err._jbox = True
    log.addHandler(err)
    if log_file:
        fh = logging.FileHandler(log_file, mode="a")
        fh.setLevel(level)
        fh.setFormatter(logging.Formatter(_FMT_FILE, "%Y-%m-%dT%H:%M:%S"))
        fh._jbox = True
        log.addHandler(fh)
    log.setLevel(level)
    log.propagate = False


def duration(s: float) -> str:
    """Seconds as '45 s', '3 min 05 s', '2 h 04 min'."""
    if s != s or s == float("inf"):
        return "?"
    s = max(0.0, s)
    if s < 60:
        return f"{s:.0f} s"
    if s < 3600:
        return f"{int(s // 60)} min {int(s % 60):02d} s"
    return f"{int(s // 3600)} h {int(s % 3600 // 60):02d} min"


def worst_guard(summary: dict, limits) -> tuple[str, float]:
    """The guard closest to tripping: (name, value / limit) from a GuardState summary."""
    ratios = {
        "energy": summary.get("energy_ratio", 0.0) / limits.energy_ratio,
        "joint_stretch": summary.get("max_joint_stretch", 0.0) / limits.joint_stretch,
        "overlap": summary.get("max_overlap_fraction", 0.0) / limits.overlap_fraction,
    }
    name = max(ratios, key=ratios.get)
    return name, float(ratios[name])


class Throughput:
    """Steps per wall second over the last ``window_s`` of wall time."""

    def __init__(self, window_s: float = WINDOW_S) -> None:
        self.window_s = window_s
        self._samples: deque[tuple[float, int]] = deque()

    def add(self, wall_s: float, step: int) -> None:
        self._samples.append((wall_s, step))
        # keep one sample older than the window, so the window is always spanned
        while len(self._samples) > 2 and self._samples[1][0] < wall_s - self.window_s:
            self._samples.popleft()

    def rate(self) -> float:
        """Steps per second over the window (NaN before two samples)."""
        if len(self._samples) < 2:
            return float("nan")
        (w0, s0), (w1, s1) = self._samples[0], self._samples[-1]
        return (s1 - s0) / (w1 - w0) if w1 > w0 else float("nan")


class RunMonitor:
    """Follows a run from ``start_step`` to ``n_steps`` of ``dt_s``: status lines and a bar.

    ``bar``: draw a tqdm bar on stderr (a terminal); ``status_every_s``: wall seconds
    between status lines (0 = none); ``guard_limits``: for the worst-guard figure.
    """

    def __init__(self, n_steps: int, dt_s: float, start_step: int = 0, *, bar: bool = False,
                 status_every_s: float = STATUS_EVERY_S, guard_limits=None,
                 clock=time.perf_counter, check_steps: int = CHECK_STEPS) -> None:
        self.n_steps, self.dt_s = n_steps, dt_s
        self.status_every_s = status_every_s
        self.check_steps = max(1, int(check_steps))
        self.limits = guard_limits
        self.clock = clock
        self.t0 = clock()
        self.last_status = self.t0
        self.last_update = self.t0
        self.tp = Throughput()
        self.tp.add(0.0, start_step)
        self.bar = _progress_bar(n_steps * dt_s) if bar else None
        if self.bar is not None:
            self.bar.update(start_step * dt_s)

    def eta_s(self, step: int) -> float:
        r = self.tp.rate()
        return (self.n_steps - step) / r if r > 0 else float("nan")

    def line(self, step: int, n_segments: int, guards: dict | None) -> str:
        total = self.n_steps * self.dt_s
        t = step * self.dt_s
        pct = 100.0 * step / self.n_steps if self.n_steps else 100.0
        parts = [f"t = {t:.1f}/{total:.1f} s ({pct:.0f} %)", f"{n_segments} segments",
                 f"{self.tp.rate():.0f} steps/s", f"ETA {duration(self.eta_s(step))}"]
        if guards is not None and self.limits is not None:
            name, frac = worst_guard(guards, self.limits)
            parts.append(f"worst guard {name} at {100 * frac:.0f} % of its limit")
        return ", ".join(parts)

    def due(self, step: int) -> bool:
        """Whether :meth:`update` has something to do after ``step`` between frames: a status
        line or a bar update is due by the wall clock, read every ``check_steps`` steps."""
        if step % self.check_steps:
            return False
        if self.status_every_s <= 0 and self.bar is None:
            return False
        now = self.clock()
        if self.bar is not None and now - self.last_update >= BAR_EVERY_S:
            return True
        return self.status_every_s > 0 and now - self.last_status >= self.status_every_s

    def update(self, step: int, n_segments: int, guards: dict | None = None) -> None:
        """Call after each frame and when :meth:`due`: feeds the bar and the status line."""
        now = self.clock()
        self.last_update = now
        self.tp.add(now - self.t0, step)
        if self.bar is not None:
            self.bar.update(step * self.dt_s - self.bar.n)
            self.bar.set_postfix_str(f"{n_segments} segments, {self.tp.rate():.0f} steps/s, "
                                     f"ETA {duration(self.eta_s(step))}", refresh=False)
        if self.status_every_s > 0 and now - self.last_status >= self.status_every_s:
            self.last_status = now
            log.info(self.line(step, n_segments, guards),
                     extra={"file_only": self.bar is not None})

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _progress_bar(total_s: float):
    from tqdm import tqdm

    # a terminal that reports no size (some ptys) would get a zero-width bar
    cols = shutil.get_terminal_size((100, 20)).columns or 100
    return tqdm(total=total_s, unit="s", desc="sim time", file=sys.stderr, ncols=cols,
                bar_format="{desc}: {n:.1f}/{total:.1f} s |{bar}| {elapsed}{postfix}")
