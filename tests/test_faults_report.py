"""``jbox report`` builds its folder as ``OUT.partial`` and renames it into place: a kill at
any moment leaves OUT absent or a whole report (never a 0-byte ``index.html``), and the next
``jbox report`` is never refused by a half-written one. A failure after the inputs were
checked leaves nothing behind either. The many-kill loop (30) is behind the ``faults``
marker; the default run kills twice.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time

import pytest

from plaiting.cli import main
from plaiting.report.place import put_in_place
from tests.conftest import kill_loop


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    from tests.conftest import SMALL

    d = tmp_path_factory.mktemp("rep")
    (d / "small.toml").write_text(SMALL)
    assert main(["run", str(d / "small.toml"), "-o", str(d / "r.h5"), "--sim-time", "0.6",
                 "--quiet"]) == 0
    return d / "r.h5"


def _whole(out) -> bool:
    """A complete report: the page ends, and its numbers parse."""
    page = (out / "index.html").read_text()
    json.loads((out / "report.json").read_text())
    return page.rstrip().endswith("</html>")


def _report_kills(run_file, tmp_path, n):
    out = tmp_path / "rep"
    argv = ["report", str(run_file), "-o", str(out), "--quiet"]
    t0 = time.time()
    r = subprocess.run([sys.executable, "-m", "plaiting.cli", *argv], capture_output=True,
                       text=True, env={**os.environ, "PYTHONPATH": os.getcwd()}, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    duration = time.time() - t0
    shutil.rmtree(out)

    def check(i):
        if out.exists():
            assert _whole(out), f"kill {i} left a half-written report"
            shutil.rmtree(out)  # so the next kill meets no report and must build it
        assert not (out / "index.html").exists()
        assert main(argv) == 0, f"the report after kill {i} was refused"
        assert _whole(out)
        assert not (tmp_path / "rep.partial").exists()
        shutil.rmtree(out)

    kill_loop(argv, check, n, 11, duration)


def test_kills_during_report_few(run_file, tmp_path):
    _report_kills(run_file, tmp_path, 2)


@pytest.mark.faults
def test_kills_during_report_many(run_file, tmp_path):
    _report_kills(run_file, tmp_path, 30)


def test_a_failing_report_leaves_nothing(run_file, tmp_path, monkeypatch, capsys):
    import plaiting.report.cli as rcli

    def boom(*a, **k):
        raise RuntimeError("figure failed")

    monkeypatch.setattr(rcli, "write_run_report", boom)
    with pytest.raises(RuntimeError):
        rcli.write_report([str(run_file)], str(tmp_path / "rep"))
    assert sorted(os.listdir(tmp_path)) == []


def test_force_over_an_old_report_and_into_a_full_folder(run_file, tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["report", str(run_file), "-o", str(out), "--quiet"]) == 0
    assert main(["report", str(run_file), "-o", str(out), "--quiet"]) == 2
    assert "report exists" in capsys.readouterr().err
    (out / "mine.txt").write_text("the user's")
    assert main(["report", str(run_file), "-o", str(out), "--quiet", "--force"]) == 0
    assert _whole(out) and (out / "mine.txt").read_text() == "the user's"
    assert sorted(os.listdir(tmp_path)) == ["rep"]


def test_moving_into_a_folder_puts_the_page_last(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    new = out / ".report.partial"
    new.mkdir()
    for name in ("index.html", "a.png", "report.json"):
        (new / name).write_text(f"new {name}")
        (out / name).write_text(f"old {name}")
    order = []
    real = os.rename

    def spy(src, dst):
        order.append((os.path.basename(src), os.path.dirname(dst)))
        if os.path.basename(dst) == "index.html" and os.path.dirname(dst) == str(out):
            assert (out / "a.png").read_text() == "new a.png"  # figures first
        real(src, dst)

    monkeypatch.setattr(os, "rename", spy)
    put_in_place(new, out)
    monkeypatch.undo()
    assert order[0] == ("index.html", str(out / ".report.old"))  # the old page went first
    assert order[-1] == ("index.html", str(out))  # the new one comes last
    assert {p.name: p.read_text() for p in out.iterdir()} == {
        n: f"new {n}" for n in ("index.html", "a.png", "report.json")}


def test_report_into_the_current_folder(run_file, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "notes.txt").write_text("mine")
    assert main(["report", str(run_file), "-o", ".", "--quiet"]) == 0
    assert _whole(tmp_path) and (tmp_path / "notes.txt").read_text() == "mine"
    assert not [n for n in os.listdir(tmp_path) if "partial" in n or n.endswith(".old")]
