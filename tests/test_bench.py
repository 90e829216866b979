"""The benchmark runs and reports its figures (no timing is asserted: figures are read, not
tested; see `jbox bench`)."""

from __future__ import annotations

import json

from plaiting.cli import main


def test_bench_reports_both_loops(capsys):
    assert main(["bench", "--json", "--sizes", "300", "--steps", "30"]) == 0
    res = json.loads(capsys.readouterr().out)
    row = res["rows"][0]
    assert row["segments"] == 300 and row["steps"] == 30
    for key in ("bare_segment_steps_per_s", "full_segment_steps_per_s", "full_over_bare",
                "bare_bbtree_segment_steps_per_s"):
        assert row[key] > 0
