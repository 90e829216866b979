"""The tilt trim replayed on a run's logged sensor readings (plaiting.report.trim_replay):
the run's own settings give back its logged ratios exactly; a window narrows the command."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from plaiting.report.trim_replay import entry_replay, main, replay

ROOT = Path(__file__).resolve().parents[1]
LEDGER = ROOT / "results" / "tilt_answer"


def _feedback_entry() -> dict:
    return json.loads(next(iter(sorted(LEDGER.glob("*enabled-True__seed-2.json")))).read_text())


def test_own_settings_give_back_the_logged_ratios_and_a_window_narrows_the_command():
    r = entry_replay(_feedback_entry(), (0.0, 10.0), from_s=260.0)
    assert r["max_diff_own"] == 0.0
    assert r["by_average_s"][0.0] == pytest.approx(r["logged"])
    # 10 s of 1 s readings: the readings decorrelate within 1-2 s, so the ratio's spread
    # falls by at least 2x (sqrt(10) for independent readings)
    assert r["by_average_s"][10.0]["sd"] < 0.5 * r["logged"]["sd"]


def test_replay_by_hand():
    """kp 0.1, no integral, a 2 s window: the mean of the readings in (t - 2, t]."""
    s = {"kp_per_deg": 0.1, "ki_per_deg_s": 0.0, "min_ratio": 0.5, "max_ratio": 1.5}
    t, m = [0.0, 1.0, 2.0, 3.0], [1.0, 3.0, -1.0, 5.0]
    np.testing.assert_allclose(replay(t, m, s), [1.1, 1.3, 0.9, 1.5])
    np.testing.assert_allclose(replay(t, m, s, 2.0), [1.1, 1.2, 1.1, 1.2])
    np.testing.assert_allclose(replay(t, m, s, 2.0, kp_per_deg=0.2), [1.2, 1.4, 1.2, 1.4])


def test_cli(tmp_path, capsys):
    assert main([str(LEDGER), "--from", "260", "--average", "0", "10"]) == 0
    out = capsys.readouterr().out
    assert "enabled-True__seed-2" in out and "10 s:" in out
    (tmp_path / "e.json").write_text(json.dumps({"name": "x", "series": {}}))
    for argv, field in (([str(tmp_path / "nope")], "entries:"),
                        ([str(tmp_path / "e.json")], "entries:"),
                        ([str(LEDGER), "--average", "-1"], "--average:")):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"error: {field}") and "\n" not in err
