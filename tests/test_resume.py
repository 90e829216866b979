"""Checkpoints: a killed run resumed from its last checkpoint ends with the same numbers as
the run that was never stopped."""

from __future__ import annotations

import os

import h5py

from plaiting.cli import main
from tests.conftest import digest_run_file, kill_after_first_checkpoint

SETS = ["--set", "run.checkpoint_interval_s=0.5", "--sim-time", "4.0", "--quiet"]


def test_killed_then_resumed_equals_unbroken(small_scenario, tmp_path):
    a = tmp_path / "a.h5"
    assert main(["run", str(small_scenario), "-o", str(a), *SETS]) == 0
    assert not os.path.exists(str(a) + ".ckpt")  # a complete run drops its checkpoint

    b = tmp_path / "b.h5"
    kill_after_first_checkpoint(b, small_scenario, *SETS)
    ck = str(b) + ".ckpt"
    assert os.path.exists(ck), "no checkpoint was written"
    if b.exists():  # the run beat the kill: nothing to resume, the test proves nothing
        raise AssertionError("run finished before it could be killed; make it longer")
    log = tmp_path / "resume.log"
    assert main(["resume", str(b), "--quiet", "--log", str(log)]) == 0
    with h5py.File(b) as f:
        assert f.attrs["status"] == "complete"
    text = log.read_text()  # the resume and its end are in the log file, even with -q
    assert f"INFO jbox: resume {b} from its last checkpoint" in text
    assert "INFO jbox: complete: resumed to step 5000, 4.00 s simulated" in text
    assert digest_run_file(a) == digest_run_file(b)


def test_resume_refuses_what_it_cannot_continue(small_scenario, tmp_path, capsys):
    out = tmp_path / "c.h5"
    assert main(["resume", str(out)]) == 2
    assert "run file not found" in capsys.readouterr().err
    assert main(["run", str(small_scenario), "-o", str(out), "--sim-time", "0.5",
                 "--quiet"]) == 0
    assert main(["resume", str(out)]) == 2
    assert "no checkpoint" in capsys.readouterr().err
