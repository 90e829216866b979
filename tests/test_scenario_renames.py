"""Renamed sections: a scenario file or ``--set`` with an old section name is refused with the
new name (exit 2, no output), while a stored scenario (run file, state, ledger entry, pickled
checkpoint) written under the old name reads as the same scenario under the new one."""

from __future__ import annotations

import pickle
import subprocess
import sys

import pytest
from conftest import SMALL

from plaiting.errors import InputError
from plaiting.scenario import load
from plaiting.scenario_sections import RENAMED_SECTIONS
from plaiting.scenario_stored import scenario_difference, stored_tables, to_toml


def _old_text(new_text: str) -> str:
    """The same stored text as an older version wrote it: every new section name old."""
    back = {new: old for old, new in RENAMED_SECTIONS.items()}
    for new, old in back.items():
        new_text = new_text.replace(f"[{new}]", f"[{old}]")
    return new_text


def test_a_file_with_an_old_section_name_is_refused_naming_the_new(tmp_path):
    p = tmp_path / "old.toml"
    p.write_text(SMALL + "\n[controller]\nsample_period_s = 0.5\n")
    with pytest.raises(InputError) as exc:
        load(p)
    assert "[controller] is now [tilt_feedback]" in exc.value.line()


def test_a_set_with_an_old_section_name_is_blamed_on_the_set(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SMALL)
    out = tmp_path / "run.h5"
    r = subprocess.run([sys.executable, "-m", "plaiting.cli", "run", str(p), "-o", str(out),
                        "--set", "controller.enabled=true"], capture_output=True, text=True)
    assert r.returncode == 2
    assert "tilt_feedback.enabled" in r.stderr and "--set" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_a_stored_scenario_under_the_old_name_is_the_same_scenario(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SMALL + "\n[tilt_feedback]\nsample_period_s = 0.5\n")
    new = to_toml(load(p))
    old = _old_text(new)
    assert "[controller]" in old and "[tilt_feedback]" not in old  # the test's own premise
    assert scenario_difference(old, new) is None
    tables = stored_tables({"scenario_toml": old.encode()})
    assert tables["tilt_feedback"]["sample_period_s"] == 0.5 and "controller" not in tables
    # and a real difference under the old name is still seen
    assert scenario_difference(old.replace("sample_period_s = 0.5", "sample_period_s = 0.25"),
                               new) == "tilt_feedback.sample_period_s"


def test_a_pickled_scenario_under_the_old_field_name_loads_under_the_new(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SMALL + "\n[tilt_feedback]\nnoise_deg = 0.25\n")
    scn = load(p)
    state = scn.__getstate__()
    fields = dict(state["__dict__"])
    fields["controller"] = fields.pop("tilt_feedback")  # as an older version pickled it
    blob = pickle.dumps(scn)
    back = pickle.loads(blob)
    back.__setstate__({**state, "__dict__": fields})
    assert back.tilt_feedback is not None and back.tilt_feedback.noise_deg == 0.25
    assert to_toml(back) == to_toml(scn)
