"""Scenario values a hostile or careless user writes: every one is exit 2 and one short line,
never a hang, a traceback, a silent coercion or a run that means nothing.

The hypothesis test fuzzes values into the small scenario and checks only validation (no
run): a value is either refused with one line of bounded length, or accepted with every
interval at least one step and every float finite.
"""

from __future__ import annotations

import math
import textwrap
import tomllib

import h5py
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dem.triggers import EveryInterval
from plaiting.cli import main
from plaiting.errors import InputError
from tests.conftest import SMALL

MAX_LINE = 400  # a one-line error echoes a value cut to a few dozen characters


def _refused(capsys, argv, *expect):
    assert main(argv) == 2, argv
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), err[:2000]
    assert len(lines[0]) <= MAX_LINE, lines[0][:400]
    for e in expect:
        assert e in lines[0], lines[0]
    assert "9" * 41 not in lines[0] and "1" * 41 not in lines[0]  # echoed values are cut
    return lines[0]


SETS = [
    # hangs before: a trigger counted one interval at a time
    (["run.frame_interval_s=1e-12"], "run.frame_interval_s"),
    (["run.checkpoint_interval_s=1e-12"], "run.checkpoint_interval_s"),
    (["tilt_feedback.sample_period_s=1e-9"], "tilt_feedback.sample_period_s"),
    # tracebacks before
    (["run.feed_time_s=inf"], "run.feed_time_s"),
    (["run.seed=99999999999999999999"], "run.seed"),
    # silent coercions before (strict types)
    (['jbox.width_m="0.15"'], "jbox.width_m"),
    (['emitter.enabled="yes"'], "emitter.enabled"),
    (["solver.iterations=10.0"], "solver.iterations"),
    (["solver.iterations=true"], "solver.iterations"),
    (['run.seed="7"'], "run.seed"),
    (["jbox.width_m=true"], "jbox.width_m"),
    # infinity where it means nothing
    (["run.frame_interval_s=inf"], "run.frame_interval_s"),
    (["run.checkpoint_interval_s=inf"], "run.checkpoint_interval_s"),
    (["puller.max_force_N=inf"], "puller.max_force_N"),
    (["run.sim_time_s=nan"], "run.sim_time_s"),
    # a segment longer than the duct is wide
    (["tow.segment_length_m=0.2", "tow.crimp_amplitude_m=0.0"], "tow.segment_length_m"),
    # no frame could be written
    (["run.sim_time_s=1e-9"], "run.sim_time_s"),
    # echoed values are cut
    (['jbox.width_m="' + "9" * 20000 + '"'], "jbox.width_m"),
]


@pytest.mark.parametrize("sets,expect", SETS, ids=[s[0][0][:40] for s in SETS])
def test_bad_value_is_one_short_line(small_scenario, tmp_path, capsys, sets, expect):
    extra = ["[tilt_feedback]\n"] if sets[0].startswith("tilt_feedback") else []
    if extra:
        small_scenario.write_text(SMALL + "\n" + "".join(extra))
    argv = ["run", str(small_scenario), "-o", str(tmp_path / "r.h5"), "--quiet"]
    for s in sets:
        argv += ["--set", s]
    _refused(capsys, argv, expect)
    assert not (tmp_path / "r.h5").exists() and not (tmp_path / "r.h5.partial").exists()


def test_seed_option_above_int64(small_scenario, tmp_path, capsys):
    _refused(capsys, ["run", str(small_scenario), "-o", str(tmp_path / "r.h5"),
                      "--seed", "99999999999999999999"], "run.seed")


@pytest.mark.parametrize("value", ["9" * 5000, "[" * 5000 + "]" * 5000, "1" * 2_000_000],
                         ids=["5000 digits", "5000 nested arrays", "2 MB file"])
def test_hostile_files_are_one_line(tmp_path, capsys, value):
    p = tmp_path / "h.toml"  # the last case is over the size cap: never parsed
    p.write_text(SMALL.split("[run]")[0] + "[run]\nseed = " + value + "\n")
    _refused(capsys, ["run", str(p), "-o", str(tmp_path / "r.h5")], str(p))


def test_section_the_scene_does_not_use(tmp_path, capsys):
    p = tmp_path / "c.toml"
    p.write_text(SMALL + "\n[capstan]\nfriction = 0.3\n")
    line = _refused(capsys, ["run", str(p), "-o", str(tmp_path / "r.h5")], "capstan")
    assert "jbox" in line and "emitter" in line  # the sections it does use


def test_sim_time_under_one_frame_interval_writes_one_frame(small_scenario, tmp_path):
    out = tmp_path / "r.h5"
    assert main(["run", str(small_scenario), "-o", str(out), "--sim-time", "0.01",
                 "--quiet"]) == 0
    with h5py.File(out) as f:
        assert f["frames/time_s"].shape[0] == 1
        assert f["frames/time_s"][0] == pytest.approx(0.01, abs=1e-3)


def test_sweep_with_a_bad_fixed_value_runs_nothing(tmp_path, capsys):
    (tmp_path / "small.toml").write_text(SMALL)
    for fixed, key in (('"run.feed_time_s" = inf', "run.feed_time_s"),
                       ('"run.sim_time_s" = 0.1', None)):
        seeds = "[1, 99999999999999999999]" if key is None else "2"
        (tmp_path / "s.toml").write_text(textwrap.dedent(f"""
            [sweep]
            base = "small.toml"
            seeds = {seeds}
            [sweep.set]
            {fixed}
            """))
        out = tmp_path / "out"
        _refused(capsys, ["sweep", str(tmp_path / "s.toml"), "-o", str(out)],
                 key or "run.seed")
        assert not out.exists()


def _counting(interval, dt, last, after, steps):
    """The reference: the trigger as it was, counting one interval at a time."""
    k = 1
    while after * dt >= k * interval - 0.5 * dt:
        k += 1
    fired = []
    for step in steps:
        fire = step == last
        while step * dt >= k * interval - 0.5 * dt:
            k += 1
            fire = True
        fired.append(fire)
    return fired


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 40), st.sampled_from([1e-3, 8e-4, 2.5e-4]), st.integers(0, 300))
def test_trigger_by_arithmetic_matches_counting(n_interval, dt, after):
    interval = n_interval * dt * 1.37  # not a whole number of steps
    steps = range(after + 1, after + 400)
    trig = EveryInterval(interval, dt, after + 399, after)
    assert [trig(s) for s in steps] == _counting(interval, dt, after + 399, after, steps)


def test_trigger_far_into_a_run_is_instant():
    trig = EveryInterval(1e-3, 1e-3, -1, after_step=10**15)  # counting would take days
    assert trig(10**15 + 1)


# --- fuzz -------------------------------------------------------------------------------------

BASE = tomllib.loads(SMALL)
KEYS = [("jbox", k) for k in BASE["jbox"]] + [("tow", k) for k in BASE["tow"]] + [
    ("emitter", "speed_m_per_min"), ("emitter", "period_s"), ("emitter", "enabled"),
    ("emitter", "jitter_m_per_s"), ("puller", "speed_m_per_min"), ("puller", "max_force_N"),
    ("puller", "nip_height_m"), ("solver", "dt_s"), ("solver", "iterations"),
    ("solver", "substeps"), ("solver", "broad_phase"), ("run", "sim_time_s"), ("run", "seed"),
    ("run", "frame_interval_s"), ("run", "feed_time_s"), ("run", "checkpoint_interval_s"),
    ("outputs", "contacts")]
LEAF = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=1e-15, max_value=10.0),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.booleans(),
    st.text(max_size=30),
)
VALUE = st.recursive(LEAF, lambda kids: st.lists(kids, max_size=4), max_leaves=8)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(KEYS), VALUE), min_size=1, max_size=3))
def test_fuzzed_values_validate_or_refuse_in_one_line(edits):
    from plaiting.scenario import validate
    from plaiting.sim.model import compile_model

    raw = {k: dict(v) for k, v in BASE.items()}
    for (section, key), value in edits:
        raw.setdefault(section, {})[key] = value
    try:
        scn = validate(raw, "fuzz.toml")
        compile_model(scn)
    except InputError as exc:
        line = exc.line()
        assert "\n" not in line and line.startswith("error: ") and len(line) <= MAX_LINE
        return
    dt = scn.solver.dt_s
    assert scn.run.frame_interval_s >= dt and scn.run.sim_time_s >= dt
    assert scn.run.checkpoint_interval_s == 0 or scn.run.checkpoint_interval_s >= dt
    for section in (scn.jbox, scn.tow, scn.emitter, scn.puller, scn.solver, scn.run):
        for v in section.model_dump().values():
            assert not isinstance(v, float) or math.isfinite(v)
    assert 0 <= scn.run.seed < 2**63


def test_nul_byte_in_base_is_one_line(tmp_path, capsys):
    p = tmp_path / "v.toml"
    p.write_text('base = "def\\u0000ault.toml"\n[run]\nsim_time_s = 0.1\n')
    line = _refused(capsys, ["run", str(p), "-o", str(tmp_path / "r.h5")], "NUL", str(p))
    assert "base" in line
    assert not (tmp_path / "r.h5").exists()


def test_nul_byte_in_the_scenario_path_is_one_line(tmp_path, capsys):
    _refused(capsys, ["model1d", str(tmp_path / "a\0b.toml")], "NUL")


def test_utf8_byte_order_mark_is_accepted(small_scenario, tmp_path):
    from plaiting.scenario import load

    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + small_scenario.read_bytes())
    assert load(p) == load(small_scenario)
    v = tmp_path / "v.toml"  # a variant with a BOM over a base with one
    v.write_bytes(b"\xef\xbb\xbf" + b'base = "bom.toml"\n[run]\nsim_time_s = 0.5\n')
    assert load(v).run.sim_time_s == 0.5
    assert load(v).jbox == load(small_scenario).jbox
