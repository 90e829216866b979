"""Fault injection: kill runs at random moments, fill the disk, start two writers on one
output, and feed every reader damaged files; print a table of the cases tried and handled.

    python -m plaiting.bench.faults [--kills 8] [--store-kills 30] [--report-kills 30]
                                    [--flips 12] [--seed 1] [--keep DIR] [--only FAMILY ...]

The families of the writes after a run (special outputs, analyse --store, report, stale
results, inputs) are in :mod:`plaiting.bench.faults_writes`; the damaged run files and
checkpoints in :mod:`plaiting.bench.faults_damage`.

"Handled" means what docs/cli.md promises: bad input is exit 2 and one line and touches no
output; a kill, an interrupt or a full disk never loses a flushed frame and the run resumes
to the numbers of an unbroken run; a second writer is refused; a damaged file is refused,
or (a flipped byte that lands where nothing is read) gives the very same numbers. Exit 1
when any case was not handled. Runs are tiny (the small test box, a few simulated seconds).
"""

from __future__ import annotations

import hashlib
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np

from plaiting.cli_help import Parser

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from plaiting.bench.fault_tools import (  # noqa: E402
    ROWS,
    inproc,
    jbox,
    one_line,
    popen,
    record,
)

FAMILIES = ("special", "store", "report", "stale", "inputs")  # plaiting.bench.faults_writes

SMALL = textwrap.dedent("""
    [jbox]
    width_m = 0.15
    inlet_height_m = 0.3
    inner_radius_m = 0.05
    outlet_height_m = 0.2

    [tow]
    crimp_amplitude_m = 0.003

    [emitter]
    period_s = 2.0
    drop_height_m = 0.02

    [puller]
    start_outlet_height_m = 0.0

    [solver]
    dt_s = 0.0008

    [run]
    sim_time_s = 3.0
    frame_interval_s = 0.25
    checkpoint_interval_s = 0.25
    """)

def digest(path: Path) -> str:
    """Hash of every number a run file holds (frames, series, tow)."""
    h = hashlib.sha256()
    with h5py.File(path, "r") as f:
        for g in ("frames", "series", "tow"):
            for k in sorted(f[g]):
                h.update(k.encode())
                h.update(np.ascontiguousarray(f[g][k][:]).tobytes())
    return h.hexdigest()[:16]


# --- kills --------------------------------------------------------------------------------

def kills(work: Path, scn: Path, n: int, rng: random.Random) -> None:
    ref = work / "unbroken.h5"
    r = jbox("run", str(scn), "-o", str(ref), "--quiet")
    want = digest(ref)
    record("kill", "unbroken reference run", r.returncode == 0, f"digest {want}")
    for i in range(n):
        sig = signal.SIGKILL if i % 2 == 0 else signal.SIGINT
        delay = rng.uniform(0.05, 2.5)
        out = work / f"kill{i}.h5"
        p = popen("run", str(scn), "-o", str(out), "--quiet")
        time.sleep(delay)
        p.send_signal(sig)
        _, err = p.communicate(timeout=300)
        name = f"{signal.Signals(sig).name} at {delay:.2f} s"
        if p.returncode == 0:
            record("kill", name, digest(out) == want, "(finished first)")
            continue
        notes, ok = [], True
        if sig == signal.SIGINT:
            ok &= p.returncode == 130 and one_line(err)
            notes.append(f"rc {p.returncode}, '{err.strip()[:70]}'")
        partial = out if out.exists() else Path(str(out) + ".partial")
        if partial.exists():
            rc, _, e = inproc("analyse", str(partial), "--only", "run")
            ok &= rc == 0
            notes.append("flushed frames read" if rc == 0 else f"unreadable: {e.strip()[:60]}")
        rc, _, e = inproc("run", str(scn), "-o", str(out), "--quiet")
        if partial.exists() or os.path.exists(str(out) + ".ckpt"):
            ok &= rc == 2  # a rerun without --force must not delete it
        if os.path.exists(str(out) + ".ckpt"):
            r = jbox("resume", str(out), "--quiet")
            same = r.returncode == 0 and digest(out) == want
            ok &= same
            notes.append("resumed = unbroken" if same else f"resume rc {r.returncode}")
        else:
            notes.append("no checkpoint yet")
        record("kill", name, ok, "; ".join(notes))


# --- disk full ----------------------------------------------------------------------------

def disk_full(work: Path, scn: Path) -> None:
    mnt = work / "fs"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(mnt)],
                       capture_output=True)
    if r.returncode != 0:
        record("disk full", "2 MB free on a tmpfs", True, "skipped: cannot mount here")
        return
    try:
        for free in (400_000, 1_600_000):
            st = os.statvfs(mnt)
            filler = mnt / "filler"
            filler.write_bytes(b"\0" * (st.f_bavail * st.f_frsize - free))
            out = mnt / "r.h5"
            r = jbox("run", str(scn), "-o", str(out), "--quiet", "--sim-time", "6")
            names = sorted(os.listdir(mnt))
            if free < 1_000_000:  # the estimate does not fit: refused before the first step
                ok = r.returncode == 2 and one_line(r.stderr) and names == ["filler"]
            else:  # stops at a frame whose writes would not fit, keeping what it wrote
                ok = r.returncode == 1 and one_line(r.stderr)
            ok &= not [x for x in names if x.endswith((".tmp", ".lock"))]
            partial = out if out.exists() else Path(str(out) + ".partial")
            rc, _, _ = inproc("analyse", str(partial), "--only", "run")
            ok &= rc == 0 or not partial.exists()
            filler.unlink()
            note = f"rc {r.returncode}, files {names}, '{r.stderr.strip()[:60]}'"
            if os.path.exists(str(out) + ".ckpt"):
                r2 = jbox("resume", str(out), "--quiet")
                ok &= r2.returncode == 0
                note += f"; resume rc {r2.returncode}"
            record("disk full", f"{free / 1e6:.1f} MB free", ok, note)
            for x in os.listdir(mnt):
                os.remove(mnt / x)
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


# --- concurrent writers -------------------------------------------------------------------

def concurrent(work: Path, scn: Path) -> None:
    out = work / "shared.h5"
    a = popen("run", str(scn), "-o", str(out), "--quiet", "--sim-time", "15")
    t0 = time.time()
    while not os.path.exists(str(out) + ".partial") and time.time() - t0 < 60:
        time.sleep(0.01)
    time.sleep(0.3)
    for case, args in (("second run --force", ("run", str(scn), "-o", str(out), "--force",
                                               "--quiet")),
                       ("resume while running", ("resume", str(out), "--quiet")),
                       ("second run", ("run", str(scn), "-o", str(out), "--quiet"))):
        r = jbox(*args)
        running = a.poll() is None
        ok = r.returncode == 2 and one_line(r.stderr)
        if "force" in case:
            ok &= str(a.pid) in r.stderr
        record("writers", case, ok and running,
               f"rc {r.returncode}, '{r.stderr.strip()[:70]}'")
    a.communicate(timeout=300)
    with h5py.File(out) as f:
        ok = a.returncode == 0 and f.attrs["status"] == "complete"
    record("writers", "first run survives", ok, f"rc {a.returncode}")
    rrd = work / "same.rrd"
    p = popen("record", str(out), "-o", str(rrd))
    r = jbox("record", str(out), "-o", str(rrd), "--force")
    p.communicate(timeout=300)
    record("writers", "two recordings of one .rrd", r.returncode in (0, 2) and (
        r.returncode == 0 or one_line(r.stderr)) and p.returncode in (0, 2),
        f"rc {p.returncode} and {r.returncode}")


def same_file(work: Path, scn: Path) -> None:
    good = work / "g.h5"
    jbox("run", str(scn), "-o", str(good), "--quiet", "--sim-time", "0.5")
    data = good.read_bytes()
    rc, _, err = inproc("record", str(good), "-o", str(good), "--force")
    record("output = input", "record g.h5 -o g.h5 --force",
           rc == 2 and one_line(err) and good.read_bytes() == data, f"rc {rc}")
    text = scn.read_text()
    rc, _, err = inproc("run", str(scn), "-o", str(scn), "--force", "--quiet")
    record("output = input", "run s.toml -o s.toml --force",
           rc == 2 and one_line(err) and scn.read_text() == text, f"rc {rc}")
    d = work / "adir"
    d.mkdir()
    t0 = time.time()
    rc, _, err = inproc("run", str(scn), "-o", str(d), "--force", "--quiet")
    record("output = input", "-o a directory", rc == 2 and one_line(err),
           f"rc {rc} after {time.time() - t0:.1f} s")


def main() -> int:
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=8)
    ap.add_argument("--store-kills", type=int, default=30)
    ap.add_argument("--report-kills", type=int, default=30)
    ap.add_argument("--flips", type=int, default=12)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--keep", metavar="DIR", help="work here and keep the files")
    ap.add_argument("--only", nargs="+", choices=["kill", "disk", "writers", "damaged",
                                                  "checkpoint", "same", *FAMILIES])
    a = ap.parse_args()
    from plaiting.bench.faults_damage import checkpoints, damaged
    from plaiting.bench.faults_writes import steps as more_steps
    rng = random.Random(a.seed)
    work = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="jbox-faults-"))
    work.mkdir(parents=True, exist_ok=True)
    scn = work / "small.toml"
    scn.write_text(SMALL)
    t0 = time.time()
    steps = {"kill": lambda: kills(work, scn, a.kills, rng),
             "disk": lambda: disk_full(work, scn),
             "writers": lambda: concurrent(work, scn),
             "damaged": lambda: damaged(work, scn, rng, a.flips),
             "checkpoint": lambda: checkpoints(work, scn),
             "same": lambda: same_file(work, scn),
             **more_steps(work, scn, rng, a.store_kills, a.report_kills)}
    try:
        for name, fn in steps.items():
            if a.only and name not in a.only:
                continue
            try:
                fn()
            except Exception as exc:  # the script itself must report, not die
                record(name, "script step", False, f"raised {exc.__class__.__name__}: {exc}")
    finally:
        if not a.keep:
            shutil.rmtree(work, ignore_errors=True)
    fams: dict[str, list[int]] = {}
    for fam, _, ok, _ in ROWS:
        fams.setdefault(fam, [0, 0])
        fams[fam][0] += 1
        fams[fam][1] += ok
    print("| family | tried | handled |\n|---|---|---|")
    for fam, (n, k) in fams.items():
        print(f"| {fam} | {n} | {k} |")
    print("\n| family | case | handled | what happened |\n|---|---|---|---|")
    for fam, case, ok, note in ROWS:
        print(f"| {fam} | {case} | {'yes' if ok else 'NO'} | {note.replace('|', '/')} |")
    n_ok = sum(r[2] for r in ROWS)
    print(f"\n{n_ok} of {len(ROWS)} cases handled in {time.time() - t0:.0f} s "
          f"(seed {a.seed})")
    return 0 if n_ok == len(ROWS) else 1


if __name__ == "__main__":
    sys.exit(main())
