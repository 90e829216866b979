"""Reports: tilt statistics, and HTML pages whose images all exist (run, several runs, sweep).

The sweep folder is made in-process (run_one per run, no Dask) from 0.5 s runs of the small
scenario, which never form an outlet bed: the report must say so. Then synthetic tilt series
are written into the runs' stored analyses (beside each run file), so the statistics and
intervals are checked against numbers known in advance.
"""

from __future__ import annotations

import base64
import json
import math
import re
import textwrap
from pathlib import Path

import numpy as np
import pytest

from plaiting.analysis.tilt_stats import effects, group_stats, mean_ci, t975, tilt_stats
from plaiting.errors import InputError
from plaiting.report.cli import write_report
from plaiting.sweep.plan import load_sweep
from plaiting.sweep.runner import _write_plan, write_summary
from plaiting.sweep.task import run_one
from tests.conftest import SMALL

SWEEP = """
[sweep]
base = "small.toml"
seeds = 3
analyses = ["bed_tilt", "inner_gap", "residence", "layer_order", "density_profile"]

[sweep.parameters]
"emitter.period_s" = [1.5, 2.0]

[sweep.set]
"run.sim_time_s" = 0.5
"""


def _images_resolve(index: Path) -> list[str]:
    """Every image is embedded (a base64 PNG, so the page stands alone) and the copy named in
    its data-file is beside the page; every link resolves. Returns the file names."""
    text = index.read_text()
    imgs = re.findall(r"<img src=[\"']data:image/png;base64,([A-Za-z0-9+/=]+)[\"'] "
                      r"data-file=[\"']([^\"']+)[\"']", text)
    assert imgs, "no images on the page"
    assert len(imgs) == text.count("<img "), "an image not embedded"
    for data, name in imgs:
        png = base64.b64decode(data)
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 1000, name
        assert (index.parent / name).read_bytes() == png, name
    for href in re.findall(r"<a href=[\"']([^\"']+)[\"']", text):
        assert (index.parent / href).exists(), href
    return [name for _, name in imgs]


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("rep")
    (d / "small.toml").write_text(SMALL)
    (d / "s.toml").write_text(textwrap.dedent(SWEEP))
    plan = load_sweep(d / "s.toml")
    out = d / "out"
    (out / "ledger").mkdir(parents=True)
    _write_plan(out, plan, out / "ledger")
    rows = [run_one(str(plan.base), spec, str(out), plan.sweep.analyses, "run",
                    str(out / "ledger")) for spec in plan.runs]
    write_summary(out, rows)
    return plan, out


def test_tilt_stats_known_series():
    t = np.arange(10.0)
    deg = [None, None, 1.0, -2.0, 6.0, 7.0, -6.0, 2.0, 3.0, 1.0]
    s = tilt_stats(t, deg, 5.0)
    assert s["bed_from_s"] == 2.0 and s["n_frames"] == 8
    assert s["frac_beyond"] == pytest.approx(3 / 8)
    assert s["first_exceed_s"] == 4.0 and s["exceeded"] == 1.0
    assert s["abs_mean_deg"] == pytest.approx(28 / 8)
    assert s["mean_deg"] == pytest.approx(12 / 8)
    never = tilt_stats(t, [0.5] * 10, 5.0)
    assert never["first_exceed_s"] is None and never["frac_beyond"] == 0.0
    empty = tilt_stats(t, [None] * 10, 5.0)
    assert empty["mean_deg"] is None and empty["n_frames"] == 0


def test_mean_ci_t_interval():
    c = mean_ci([1.0, 2.0, 3.0, None])
    assert c["n"] == 3 and c["mean"] == 2.0
    assert c["half_width"] == pytest.approx(4.302653 * 1.0 / math.sqrt(3))  # t_{0.975, 2}
    assert mean_ci([4.0])["half_width"] is None
    assert mean_ci([])["mean"] is None
    assert t975(1000) == pytest.approx(1.962, abs=0.002)


def test_effects_rank_parameters():
    runs = []
    for a in (1, 2):
        for b in ("x", "y"):
            for seed in range(3):
                v = 3.0 * a + (0.1 if b == "y" else 0.0) + 0.01 * seed
                runs.append({"params": {"a": a, "b": b},
                             "tilt": tilt_stats([0.0, 1.0], [v, v], 5.0)})
    groups = {k: group_stats(runs, k) for k in ("a", "b")}
    eff = effects(groups, "abs_mean_deg")
    assert [e["parameter"] for e in eff] == ["a", "b"]
    assert eff[0]["range"] == pytest.approx(3.0) and eff[0]["beyond_ci"] is True


def test_run_report_short_run_has_images_and_notes(sweep_dir, tmp_path):
    _, out = sweep_dir
    run = sorted(out.glob("*.h5"))[0]
    info = write_report([str(run)], str(tmp_path / "r"))
    idx = Path(info["index"])
    srcs = _images_resolve(idx)
    # no panel without data: tilt, gap, residence, layer order and the four dislocation
    # panels (no outlet bed: no bed order; nothing pulled) are named in a note instead
    assert set(srcs) == {"snapshots.png", "density.png"}
    text = idx.read_text()
    assert "Bed tilt: not measured (no outlet bed" in text
    assert "Not shown, no data yet: bed tilt" in text
    assert "inner gap: " in text and "residence: " in text and "Dislocations" not in text
    assert "Spatial layer order in the outlet bed: not measured" in text
    assert "Pull force: not measured" in text and " Hz" not in text
    for claim in ("Kendall tau 0", "Kendall tau 1", "Inner gap: 1", "peaks"):
        assert claim not in " ".join(info["summary"]), claim
    assert "Red dashed lines" not in text  # no caption of a panel that is not there
    # up front: how long this box takes to fill (bend + both ducts up to the 0 m start
    # height, pi (0.2^2 - 0.05^2) / 2 = 0.0589 m^2, at U t = 0.5 m/s x 4 mm)
    assert info["fill_note"].startswith("This run is 0.5 s long; for this scenario the outlet "
                                        "bed forms after about 29 s")
    for label in ("seed, status", "made by", "run on", "report written", "box"):
        assert f"<th>{label}</th>" in text
    assert "Definitions" in text and "positive when the outer-wall side" in text
    nums = json.loads((idx.parent / "report.json").read_text())
    assert nums["snapshots"] and nums["tilt_stats"]["mean_deg"] is None
    with pytest.raises(InputError, match="report exists"):
        write_report([str(run)], str(tmp_path / "r"))


def test_several_runs_report(sweep_dir, tmp_path):
    _, out = sweep_dir
    runs = sorted(str(p) for p in out.glob("*.h5"))[:2]
    idx = Path(write_report(runs, str(tmp_path / "m"))["index"])
    assert "several runs" in idx.read_text()
    for sub in ("run_000", "run_001"):
        _images_resolve(idx.parent / sub / "index.html")


def test_sweep_report_null_then_synthetic_tilt(sweep_dir, tmp_path):
    plan, out = sweep_dir
    idx = Path(write_report([str(out)], str(tmp_path / "s0"))["index"])
    _images_resolve(idx)
    assert "No complete run formed an outlet bed" in idx.read_text()

    # synthetic tilt: period 1.5 tilts 2 deg more than 2.0; seeds add 0, 0.5, 1 deg (put
    # in the ledger entries, which the report reads)
    t = np.linspace(0.0, 10.0, 41)
    for spec in plan.runs:
        base = 6.0 if spec.params["emitter.period_s"] == 1.5 else 4.0
        deg = base + 0.5 * (spec.seed - 1) + np.sin(t)
        deg[:4] = np.nan
        p = out / "ledger" / f"{spec.name}.json"
        e = json.loads(p.read_text())
        e["series"]["bed_tilt"].update(t_s=t.tolist(), deg=[None if np.isnan(x) else x
                                                            for x in deg])
        p.write_text(json.dumps(e))
    info = write_report([str(out)], str(tmp_path / "s1"), threshold_deg=5.0)
    idx = Path(info["index"])
    srcs = _images_resolve(idx)
    assert {"tilt_by_emitter.period_s.png", "effects.png", "tilt_series.png"} <= set(srcs)
    nums = json.loads((idx.parent / "report.json").read_text())
    g = {x["value"]: x for x in nums["groups"]["emitter.period_s"]}
    exp15 = [float(np.mean(np.abs(6.0 + 0.5 * s + np.sin(t[4:])))) for s in range(3)]
    assert g[1.5]["abs_mean_deg"]["mean"] == pytest.approx(np.mean(exp15))
    assert g[1.5]["abs_mean_deg"]["half_width"] == pytest.approx(
        4.302653 * np.std(exp15, ddof=1) / math.sqrt(3))
    assert g[1.5]["n_exceeded"] == 3
    eff = nums["effects"]["abs_mean_deg"][0]
    assert eff["parameter"] == "emitter.period_s"
    assert eff["range"] == pytest.approx(2.0, abs=0.05)
    assert any("emitter.period_s moves it most" in line for line in info["summary"])
