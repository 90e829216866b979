"""Run logging: the periodic status line, the recent-throughput ETA, -v/-q and --log."""

from __future__ import annotations

import logging

import pytest

from dem.guards import GuardLimits
from plaiting.runlog import RunMonitor, Throughput, configure, duration, worst_guard


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_throughput_uses_the_recent_window_only():
    tp = Throughput(window_s=10.0)
    # 1000 steps/s for 60 s, then 100 steps/s for 30 s (the box has filled)
    step = 0
    for w in range(0, 61):
        tp.add(float(w), step)
        step += 1000
    step -= 1000
    for w in range(61, 91):
        step += 100
        tp.add(float(w), step)
    # the whole-run average would be (60000 + 3000) / 90 = 700 steps/s
    assert tp.rate() == pytest.approx(100.0, rel=0.01)


class Collect(logging.Handler):
    def __init__(self):
        super().__init__(logging.DEBUG)
        self.lines = []

    def emit(self, record):
        self.lines.append(record.getMessage())


def test_status_lines_every_interval_with_sim_time_segments_rate_eta_guard():
    clock = Clock()
    mon = RunMonitor(n_steps=10_000, dt_s=0.001, status_every_s=30.0,
                     guard_limits=GuardLimits(), clock=clock)
    guards = {"energy_ratio": 0.1, "max_joint_stretch": 0.05, "max_overlap_fraction": 0.4}
    log, h = logging.getLogger("jbox"), Collect()
    log.addHandler(h)
    old = log.level
    log.setLevel(logging.INFO)
    try:
        for k in range(1, 101):  # 100 steps per wall second
            clock.t += 1.0
            mon.update(100 * k, n_segments=50 + k, guards=guards)
    finally:
        log.removeHandler(h)
        log.setLevel(old)
    lines = h.lines
    assert len(lines) == 3  # at 30, 60, 90 s of wall time
    first = lines[0]
    assert first.startswith("t = 3.0/10.0 s (30 %), 80 segments, 100 steps/s")
    # 7000 steps left at 100 steps/s
    assert "ETA 1 min 10 s" in first
    # overlap 0.4 of a limit of 1.0 beats joint stretch 0.05 of 0.25 (20 %)
    assert first.endswith("worst guard overlap at 40 % of its limit")


def test_due_reads_the_clock_every_check_steps_and_follows_wall_time():
    class Counting(Clock):
        reads = 0

        def __call__(self):
            Counting.reads += 1
            return super().__call__()

    clock = Counting()
    mon = RunMonitor(n_steps=100_000, dt_s=0.001, status_every_s=1.0, clock=clock,
                     check_steps=16)
    reads0 = Counting.reads
    due = []
    for step in range(1, 641):  # 640 steps of 1/64 s of wall time (exact in binary): 10 s
        clock.t += 1 / 64
        if mon.due(step):
            due.append(step)
            mon.update(step, n_segments=10)
    assert Counting.reads - reads0 == 640 // 16 + len(due)  # one look per 16 steps
    assert due == list(range(64, 641, 64))  # once per wall second, though no frame came
    quiet = RunMonitor(n_steps=100, dt_s=0.001, status_every_s=0.0, clock=clock)
    assert not any(quiet.due(s) for s in range(1, 101))  # no status, no bar: never


def test_worst_guard_and_duration():
    assert worst_guard({"energy_ratio": 0.9, "max_joint_stretch": 0.2,
                        "max_overlap_fraction": 0.1}, GuardLimits()) == ("energy", 0.9)
    assert duration(42.4) == "42 s"
    assert duration(185) == "3 min 05 s"
    assert duration(7440) == "2 h 04 min"
    assert duration(float("nan")) == "?"


def test_configure_quiet_verbose_and_log_file(tmp_path, capsys):
    log = logging.getLogger("jbox")
    path = tmp_path / "run.log"
    try:
        configure(quiet=True, log_file=str(path))
        log.info("an info line")
        log.warning("a warning")
        err = capsys.readouterr().err
        assert "a warning" in err and "an info line" not in err
        text = path.read_text()
        assert "INFO jbox: an info line" in text and "WARNING jbox: a warning" in text
        configure(verbose=1)
        log.debug("a debug line")
        assert "a debug line" in capsys.readouterr().err
        assert "a debug line" not in path.read_text()  # the file handler was replaced
    finally:
        configure()
