"""Fault injection, part two: the writes after a run, special outputs, stale results, the
attribute checksums and inputs that used to be tracebacks. Families of
``python -m plaiting.bench.faults`` (see there for what "handled" means):

- ``special``: outputs that are a FIFO, a socket, and (as root) a character and a block
  device made with mknod, for every writing command, with and without --force: exit 2, one
  line, the node untouched.
- ``store``: SIGKILL ``analyse --store`` at random moments (``--store-kills``), and run it on
  a full disk: the run file bit for bit as it was, the stored analysis absent or whole.
- ``report``: SIGKILL ``jbox report`` at random moments (``--report-kills``): the report
  folder absent or whole, and the next report not refused.
- ``stale``: a stored analysis of an interrupted run after ``jbox resume`` (the report says
  complete), and a same-scenario checkpoint of a sibling run that is ahead (refused).
- ``inputs``: a NUL byte in a scenario's base and path, a UTF-8 BOM, a run that cannot fit
  on the disk.
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import shutil
import signal
import socket
import stat
import subprocess
import time
from pathlib import Path

import h5py

from plaiting.bench.fault_tools import inproc, jbox, one_line, popen, record


def _sha(p) -> str:
    return hashlib.sha256(Path(p).read_bytes()).hexdigest()


# --- special outputs ----------------------------------------------------------------------

def _make_special(kind: str, p: Path) -> None:
    if kind == "FIFO":
        os.mkfifo(p)
    elif kind == "socket":
        s = socket.socket(socket.AF_UNIX)
        s.bind(str(p))
        s.close()
    elif kind == "char device":
        os.mknod(p, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    else:
        os.mknod(p, stat.S_IFBLK | 0o600, os.makedev(7, 0))


def special_outputs(work: Path, scn: Path) -> None:
    run = work / "sp.h5"
    jbox("run", str(scn), "-o", str(run), "--quiet", "--sim-time", "0.3")
    kinds = ["FIFO", "socket"] + (["char device", "block device"] if os.geteuid() == 0 else [])
    for kind in kinds:
        out = work / "special"
        for force in ((), ("--force",)):
            for cmd in (("run", str(scn), "-o", str(out), "--quiet", "--sim-time", "0.1"),
                        ("record", str(run), "-o", str(out)),
                        ("export", str(run), "-o", str(out)),
                        ("report", str(run), "-o", str(out))):
                _make_special(kind, out)
                ino = os.lstat(out).st_ino
                rc, _, err = inproc(*cmd, *force)
                after = os.lstat(out)
                ok = rc == 2 and one_line(err) and after.st_ino == ino and not stat.S_ISREG(
                    after.st_mode) and "not a regular file" in err
                record("special output", f"{cmd[0]} -o {kind} {' '.join(force)}".strip(), ok,
                       f"rc {rc}, '{err.strip()[:60]}'")
                os.remove(out)
    if os.geteuid() != 0:
        record("special output", "char and block devices", True, "skipped: mknod needs root")


# --- analyse --store ----------------------------------------------------------------------

def _interrupted_run(work: Path, scn: Path, name: str) -> Path:
    """A run stopped by SIGINT after its first checkpoint (status interrupted)."""
    out = work / name
    p = popen("run", str(scn), "-o", str(out), "--quiet")
    t0 = time.time()
    while not os.path.exists(f"{out}.ckpt") and time.time() - t0 < 120:
        time.sleep(0.005)
    p.send_signal(signal.SIGINT)
    p.communicate(timeout=300)
    return out


def _stored_ok(run: Path) -> tuple[bool, str]:
    from plaiting.analysis.stored import analysis_path, read_stored

    if not os.path.exists(analysis_path(run)):
        return True, "none stored"
    doc = read_stored(run)
    return doc is not None, "stored whole" if doc is not None else "stored analysis damaged"


def _kill_at_random(args, n: int, rng: random.Random, check, family: str) -> None:
    t0 = time.time()
    r = jbox(*args)
    duration = time.time() - t0
    record(family, f"one {args[0]} without a kill", r.returncode == 0,
           f"rc {r.returncode}, {duration:.1f} s")
    check(-1)
    for i in range(n):
        delay = rng.uniform(0.0, 1.1 * duration)
        p = popen(*args)
        time.sleep(delay)
        p.kill()
        p.communicate(timeout=300)
        ok, note = check(i)
        record(family, f"SIGKILL at {delay:.2f} s", ok, note)


def store_faults(work: Path, scn: Path, n: int, rng: random.Random) -> None:
    from plaiting.analysis.stored import analysis_path

    run = _interrupted_run(work, scn, "st.h5")
    before = _sha(run)

    def check(i):
        same = _sha(run) == before
        ok, note = _stored_ok(run)
        rc, _, _ = inproc("analyse", str(run), "--only", "run")
        if i % 3 == 2:  # a stored analysis is sometimes there when the next kill comes
            inproc("analyse", str(run), "--store", "-q")
        return same and ok and rc == 0, f"run file {'unchanged' if same else 'CHANGED'}, " \
            f"{note}, reads {'ok' if rc == 0 else rc}"

    _kill_at_random(("analyse", str(run), "--store", "-q"), n, rng, check, "analyse --store")
    os.remove(analysis_path(run))
    _store_full_disk(work, run)


def _store_full_disk(work: Path, run: Path) -> None:
    mnt = work / "fs2"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(mnt)],
                       capture_output=True)
    if r.returncode != 0:
        record("analyse --store", "full disk", True, "skipped: cannot mount here")
        return
    try:
        dst = mnt / "r.h5"
        shutil.copyfile(run, dst)
        before = _sha(dst)
        st = os.statvfs(mnt)
        (mnt / "filler").write_bytes(b"\0" * (st.f_bavail * st.f_frsize))
        r = jbox("analyse", str(dst), "--store", "--json")
        names = sorted(os.listdir(mnt))
        ok = r.returncode == 1 and one_line(r.stderr) and _sha(dst) == before
        ok &= names == ["filler", "r.h5"] and bool(json.loads(r.stdout))
        record("analyse --store", "full disk", ok,
               f"rc {r.returncode}, files {names}, '{r.stderr.strip()[:60]}'")
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


# --- report -------------------------------------------------------------------------------

def report_faults(work: Path, scn: Path, n: int, rng: random.Random) -> None:
    run = work / "rp.h5"
    jbox("run", str(scn), "-o", str(run), "--quiet", "--sim-time", "0.6")
    out = work / "rep"

    def whole() -> bool:
        page = (out / "index.html").read_text()
        json.loads((out / "report.json").read_text())
        return page.rstrip().endswith("</html>")

    def check(i):
        notes, ok = [], True
        if out.exists():
            w = whole()
            ok &= w
            notes.append("report whole" if w else "HALF-WRITTEN report")
        else:
            notes.append("no report")
        shutil.rmtree(out, ignore_errors=True)
        if i % 5 == 4 or i == n - 1:  # the next report is not refused (and cleans up)
            rc, _, err = inproc("report", str(run), "-o", str(out), "--quiet")
            ok &= rc == 0 and whole() and not Path(f"{out}.partial").exists()
            notes.append(f"next report rc {rc}")
            shutil.rmtree(out, ignore_errors=True)
        return ok, ", ".join(notes)

    _kill_at_random(("report", str(run), "-o", str(out), "--quiet"), n, rng, check,
                    "report")


# --- stale results ------------------------------------------------------------------------

def stale_faults(work: Path, scn: Path) -> None:
    run = _interrupted_run(work, scn, "sa.h5")
    inproc("analyse", str(run), "--store", "-q")
    r = jbox("resume", str(run), "--quiet")
    rep = work / "sa_rep"
    rc, _, err = inproc("report", str(run), "-o", str(rep), "--quiet")
    m = json.loads((rep / "report.json").read_text())["metrics"]["run"] if rc == 0 else {}
    with h5py.File(run) as f:
        steps, status = int(f.attrs["steps"]), str(f.attrs["status"])
    ok = r.returncode == 0 and rc == 0 and m.get("status") == status == "complete"
    ok &= m.get("steps") == steps
    record("stale result", "analyse --store, resume, report", ok,
           f"report says {m.get('status')} at step {m.get('steps')}; the file {status} at "
           f"step {steps}")
    # a sibling of the same run goes further, then its checkpoint is put beside this one
    killed = work / "kb.h5"
    p = popen("run", str(scn), "-o", str(killed), "--quiet")
    t0 = time.time()
    while not os.path.exists(f"{killed}.ckpt") and time.time() - t0 < 120:
        time.sleep(0.005)
    p.kill()
    p.communicate()
    mine = work / "mine"
    mine.mkdir()
    for suffix in (".partial", ".ckpt"):
        shutil.copyfile(f"{killed}{suffix}", mine / f"kb.h5{suffix}")
    with h5py.File(mine / "kb.h5.partial") as f:
        n_mine = f["frames/time_s"].shape[0]
    p = popen("resume", str(killed), "--quiet")
    t0 = time.time()
    while _ckpt_frames(killed) <= n_mine and time.time() - t0 < 120:  # until it is ahead
        time.sleep(0.005)
    p.kill()
    p.communicate()
    shutil.copyfile(f"{killed}.ckpt", mine / "kb.h5.ckpt")
    before = _sha(mine / "kb.h5.partial")
    rc, _, err = inproc("resume", str(mine / "kb.h5"), "--quiet")
    ok = rc == 2 and one_line(err) and "ahead" in err and _sha(mine / "kb.h5.partial") == before
    record("stale result", "a sibling's checkpoint that is ahead", ok,
           f"rc {rc}, '{err.strip()[:70]}'")


def _ckpt_frames(run: Path) -> int:
    from plaiting.sim.checkpoint import CheckpointError, read_header

    try:
        return read_header(str(run))[0]["progress"]["frames"]
    except (CheckpointError, KeyError):  # being rewritten, or none yet
        return 0


# --- inputs -------------------------------------------------------------------------------

def input_faults(work: Path, scn: Path) -> None:
    v = work / "nul.toml"
    v.write_text('base = "sm\\u0000all.toml"\n')
    rc, _, err = inproc("run", str(v), "-o", str(work / "nul.h5"))
    record("input", "NUL byte in base", rc == 2 and one_line(err) and "NUL" in err,
           f"rc {rc}, '{err.strip()[:60]}'")
    rc, _, err = inproc("model1d", str(work / "a\0b.toml"))
    record("input", "NUL byte in the scenario path", rc == 2 and one_line(err),
           f"rc {rc}, '{err.strip()[:60]}'")
    bom = work / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + scn.read_bytes())
    rc, out, err = inproc("model1d", str(bom), "--json")
    record("input", "UTF-8 BOM at the start", rc == 0, f"rc {rc} (accepted)")
    big = work / "big.h5"
    rc, _, err = inproc("run", str(scn), "-o", str(big), "--sim-time", "1e5", "--set",
                        "run.frame_interval_s=0.0008", "--quiet")
    record("input", "a run that cannot fit on the disk", rc == 2 and one_line(err)
           and "estimated" in err and "free" in err and not big.exists()
           and not Path(f"{big}.partial").exists(), f"rc {rc}, '{err.strip()[:90]}'")


def steps(work: Path, scn: Path, rng: random.Random, store_kills: int, report_kills: int
          ) -> dict:
    """The families of this module as the fault script's steps."""
    return {"special": lambda: special_outputs(work, scn),
            "store": lambda: store_faults(work, scn, store_kills, rng),
            "report": lambda: report_faults(work, scn, report_kills, rng),
            "stale": lambda: stale_faults(work, scn),
            "inputs": lambda: input_faults(work, scn)}
