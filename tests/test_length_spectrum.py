"""The out-of-sequence length spectrum: re-binning keeps each run's counts, and the held-out
test finds a second mode that the lengths have and none where they have one mode only."""

import numpy as np
import pytest

from plaiting.analysis.bed_order import distribution
from plaiting.analysis.length_spectrum import density_on, grid_of, second_mode_cells, spectrum

SEG = 0.01  # m, the segment length: lengths up to 1.5 segments count as in sequence


def _run(rng, n_measured, n_short, n_long, long_m=0.2):
    """One run's histogram (as its ledger entry keeps it): ``n_short`` lengths about 2.5 cm
    and ``n_long`` about ``long_m`` (log-normal, 25 % spread), the rest in sequence."""
    v = np.concatenate([np.exp(rng.normal(np.log(0.025), 0.35, n_short)),
                        np.exp(rng.normal(np.log(long_m), 0.25, n_long)),
                        np.zeros(n_measured - n_short - n_long)])
    d = distribution(v, SEG)
    return np.asarray(d["edges_m"]), np.asarray(d["counts"]), d["n"]


def test_rebinning_keeps_each_runs_share_out_of_sequence():
    rng = np.random.default_rng(1)
    runs = [_run(rng, 3000, 150, 40) for _ in range(3)]
    grid = grid_of(runs)
    for e, c, n in runs:
        dens = density_on(grid, e, c, n)
        share = float((dens * np.diff(np.log(grid))).sum())
        assert share == pytest.approx(c.sum() / n, rel=1e-9)


def test_a_second_mode_the_lengths_have_is_found_at_its_length():
    rng = np.random.default_rng(2)
    sp = spectrum([_run(rng, 3000, 150, 40) for _ in range(16)])
    m = sp["second_mode"]
    assert m["verdict"] == "second mode"
    assert 0.14 < m["mode_m"] < 0.28  # the long population's 20 cm, within a cell or so
    assert m["trough_m"] < m["mode_m"]
    assert m["difference"]["ci_low"] > 0


def test_one_falling_population_has_no_second_mode():
    rng = np.random.default_rng(3)
    sp = spectrum([_run(rng, 3000, 190, 0) for _ in range(16)])
    assert sp["second_mode"]["verdict"] != "second mode"


def test_a_flat_tail_gives_no_second_mode_on_the_held_out_runs():
    """Lengths spread evenly in ln(length) over 6-60 cm beside the short mode: the locating
    runs find wiggles there, and the held-out runs do not confirm them (ten sets of runs;
    most of them get as far as the held-out test)."""
    verdicts = []
    for seed in range(10):
        rng = np.random.default_rng(seed)
        runs = []
        for _ in range(16):
            v = np.concatenate([np.exp(rng.normal(np.log(0.025), 0.35, 150)),
                                np.exp(rng.uniform(np.log(0.06), np.log(0.6), 60)),
                                np.zeros(2790)])
            d = distribution(v, SEG)
            runs.append((np.asarray(d["edges_m"]), np.asarray(d["counts"]), d["n"]))
        verdicts.append(spectrum(runs)["second_mode"]["verdict"])
    assert "second mode" not in verdicts
    assert sum(v in ("none", "unresolved") for v in verdicts) >= 5


def test_too_few_runs_are_not_testable():
    rng = np.random.default_rng(4)
    sp = spectrum([_run(rng, 3000, 150, 40) for _ in range(3)])
    assert sp["second_mode"]["verdict"] == "not testable"


def test_the_mode_cells_of_a_curve():
    d = np.array([1.0, 5.0, 3.0, 1.0, 0.5, 1.5, 2.0, 1.0, 0.2])
    assert second_mode_cells(d) == (4, 6)
    assert second_mode_cells(np.array([5.0, 3.0, 2.0, 1.0])) is None
