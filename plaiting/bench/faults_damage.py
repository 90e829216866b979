"""Fault injection, damaged inputs: every reader fed a damaged run file, and resume fed a
damaged checkpoint pair (part of ``python -m plaiting.bench.faults``; see there for what
"handled" means).

A good run file is made once, then copied and damaged one way at a time: truncated, emptied,
replaced (by text, a folder, another HDF5 file), a dataset or attribute removed or edited
(with and without its checksums rewritten), a byte flipped in the data or at random places.
``analyse``, ``record`` and ``report`` must each refuse it (exit 2, one line, no output) or,
where the damage lands where nothing is read, give the very same numbers. A checkpoint pair
caught by a kill is damaged the same way; ``resume`` must refuse it without touching the
run file, and resume the good pair.
"""

from __future__ import annotations

import contextlib
import json
import os
import random
import shutil
import time
from pathlib import Path

import h5py

from plaiting.bench.fault_tools import inproc, jbox, one_line, popen, record


def _edit(fn):
    def do(p: Path) -> None:
        with h5py.File(p, "r+") as f:
            fn(f)
    return do


def _replace_with(fn):
    def do(p: Path) -> None:
        os.remove(p)
        fn(p)
    return do


def _new_h5(fn):
    def make(p: Path) -> None:
        with h5py.File(p, "w") as f:
            fn(f)
    return make


def _flip_at(offset_of, xor: int = 0x10):
    def do(p: Path) -> None:
        off = offset_of(p)
        with open(p, "r+b") as fh:
            fh.seek(off)
            b = fh.read(1)
            fh.seek(off)
            fh.write(bytes([b[0] ^ xor]))
    return do


def _chunk_offset(name: str, extra: int):
    def off(p: Path) -> int:
        with h5py.File(p, "r") as f:
            return f[name].id.get_chunk_info(0).byte_offset + extra
    return off


def _set(name, index, value):
    def fn(f):
        f[name][index] = value
    return fn


def _resealed(fn):
    def do(f):
        from dem.io.digests import attrs_digest, meta_digest

        fn(f)
        f.attrs["meta_sha256"] = meta_digest(f)
        f.attrs["attrs_sha256"] = attrs_digest(f)
    return do


def corruptions(rng: random.Random, n_flips: int, size: int) -> dict:
    c = {
        "truncated to 1/2": lambda p: os.truncate(p, size // 2),
        "truncated to 512 B": lambda p: os.truncate(p, 512),
        "truncated by 100 B": lambda p: os.truncate(p, size - 100),
        "empty": lambda p: os.truncate(p, 0),
        "text": lambda p: p.write_text("hello, not HDF5\n"),
        "directory": _replace_with(lambda p: p.mkdir()),
        "other HDF5": _replace_with(_new_h5(lambda f: f.create_dataset("x", data=[1, 2]))),
        "schema attribute only": _replace_with(_new_h5(
            lambda f: f.attrs.__setitem__("schema_version", 1))),
        "missing frames/position_m": _edit(lambda f: f.__delitem__("frames/position_m")),
        "missing /tow": _edit(lambda f: f.__delitem__("tow")),
        "schema_version 99": _edit(lambda f: f.attrs.__setitem__("schema_version", 99)),
        "schema_version 'one'": _edit(lambda f: f.attrs.__setitem__("schema_version", "one")),
        "no schema_version": _edit(lambda f: f.attrs.__delitem__("schema_version")),
        "count[-1] = 10**9": _edit(_set("frames/count", -1, 10**9)),
        "start[1] shifted": _edit(_set("frames/start", 1, 3)),
        "step[1] = 0": _edit(_set("frames/step", 1, 0)),
        "seg_id out of order": _edit(_set("frames/seg_id", 2, 0)),
        "flip in position data": _flip_at(_chunk_offset("frames/position_m", 17)),
        "flip in series data": _flip_at(_chunk_offset("series/kinetic_energy_J", 801)),
        "scenario text damaged": _edit(lambda f: f.attrs.__setitem__("scenario_toml",
                                                                     "[run\nx=")),
        "meta_sha256 deleted": _edit(lambda f: f.attrs.__delitem__("meta_sha256")),
        "attrs_sha256 deleted": _edit(lambda f: f.attrs.__delitem__("attrs_sha256")),
        "status edited": _edit(lambda f: f.attrs.__setitem__("status", "interrupted")),
        "steps = 99999": _edit(lambda f: f.attrs.__setitem__("steps", 99999)),
        "wall_s = -5": _edit(lambda f: f.attrs.__setitem__("wall_s", -5.0)),
        "series/pull_force_N deleted": _edit(lambda f: f.__delitem__("series/pull_force_N")),
        "guards not JSON, checksums rewritten": _edit(_resealed(
            lambda f: f.attrs.__setitem__("guards", "{not json"))),
        "steps = -5, checksums rewritten": _edit(_resealed(
            lambda f: f.attrs.__setitem__("steps", -5))),
    }
    for i in range(n_flips):
        off = rng.randrange(0, 4096) if i % 2 == 0 else rng.randrange(0, size)
        where = "metadata region" if i % 2 == 0 else "anywhere"
        c[f"flip at byte {off} ({where})"] = _flip_at(lambda p, o=off: o, rng.choice(
            [0x01, 0x10, 0x80, 0xFF]))
    return c


def _numbers(analyse_json: str) -> dict:
    """The analysis without its own timings (analysis_info: wall seconds)."""
    d = json.loads(analyse_json)
    d.pop("analysis_info", None)
    return d


def damaged(work: Path, scn: Path, rng: random.Random, n_flips: int) -> None:
    good = work / "good.h5"
    r = jbox("run", str(scn), "-o", str(good), "--quiet", "--sim-time", "1.0")
    assert r.returncode == 0, r.stderr
    rc, base_json, _ = inproc("analyse", str(good), "--json")
    size = good.stat().st_size
    for case, fn in corruptions(rng, n_flips, size).items():
        bad = work / "bad.h5"
        if bad.is_dir():
            bad.rmdir()
        shutil.copyfile(good, bad)
        fn(bad)
        results, ok = [], True
        rc, out, err = inproc("analyse", str(bad), "--json")
        same = rc == 0 and _numbers(out) == _numbers(base_json)
        ok &= (rc == 2 and one_line(err)) or same
        results.append(f"analyse {rc}" + (" (same numbers)" if same else ""))
        rrd = work / "bad.rrd"
        rc, _, err = inproc("record", str(bad), "-o", str(rrd), "--force")
        ok &= (rc == 2 and one_line(err) and not rrd.exists()) or (rc == 0 and same)
        results.append(f"record {rc}")
        rep = work / "rep"
        shutil.rmtree(rep, ignore_errors=True)
        rc, _, err = inproc("report", str(bad), "-o", str(rep))
        ok &= (rc == 2 and one_line(err) and not rep.exists()) or (rc == 0 and same)
        results.append(f"report {rc}")
        shutil.rmtree(rep, ignore_errors=True)
        with contextlib.suppress(FileNotFoundError):
            rrd.unlink()
        record("damaged run file", case, ok, ", ".join(results))


def checkpoints(work: Path, scn: Path) -> None:
    pairs = {}
    for seed in (1, 2):
        out = work / f"ck{seed}.h5"
        p = popen("run", str(scn), "-o", str(out), "--quiet", "--seed", str(seed))
        t0 = time.time()
        while not os.path.exists(str(out) + ".ckpt") and time.time() - t0 < 60:
            time.sleep(0.005)
        p.kill()
        p.communicate()
        pairs[seed] = out

    def fresh() -> Path:
        d = work / "ckcase"
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir()
        for suffix in (".partial", ".ckpt"):
            shutil.copyfile(str(pairs[1]) + suffix, d / f"r.h5{suffix}")
        return d / "r.h5"

    cases = {
        "garbage checkpoint": lambda r: Path(str(r) + ".ckpt").write_bytes(os.urandom(4000)),
        "truncated checkpoint": lambda r: os.truncate(str(r) + ".ckpt", 1000),
        "empty checkpoint": lambda r: os.truncate(str(r) + ".ckpt", 0),
        "checkpoint of another run (seed 2)": lambda r: shutil.copyfile(
            str(pairs[2]) + ".ckpt", str(r) + ".ckpt"),
        "truncated run file beside a good checkpoint": lambda r: os.truncate(
            str(r) + ".partial", 3000),
        "run file with schema 99": lambda r: _edit(lambda f: f.attrs.__setitem__(
            "schema_version", 99))(Path(str(r) + ".partial")),
        "run file with count[-1] = 10**9": lambda r: _edit(_set("frames/count", -1, 10**9))(
            Path(str(r) + ".partial")),
    }
    for case, fn in cases.items():
        r = fresh()
        fn(r)
        before = Path(str(r) + ".partial").read_bytes()
        rc, _, err = inproc("resume", str(r), "--quiet")
        ok = rc == 2 and one_line(err) and Path(str(r) + ".partial").read_bytes() == before
        record("checkpoint", case, ok, f"rc {rc}, '{err.strip()[:70]}'")
    r = fresh()
    rc, _, err = inproc("resume", str(r), "--quiet")
    record("checkpoint", "good pair resumes", rc == 0, f"rc {rc}")
