"""Run files reach the disk one whole commit at a time (dem.io.journal).

A kill between two of HDF5's writes of a flush used to leave a partial of two flushes
(datasets of different lengths, attributes failing their checksum) or one HDF5 refuses (its
structures past the superblock's end of allocation: every frame lost). The writer now
writes through a redo journal. Here: the file bytes are HDF5's own; writes not committed
never reach the disk; a commit cut short after its journal is read through by a reader and
redone by a writer; a damaged journal is one clear error; and a real run killed at every
one of its commit's system calls (strace's fault injection) leaves a partial that opens
with every frame committed before the kill.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import h5py
import numpy as np
import pytest

import dem.io.journal as journal
from dem.io.journal import JournaledFile, JournalError, has_journal, open_overlay
from dem.io.reader import RunFileError, open_run


def _append(f: h5py.File, k: int) -> None:
    d = f["x"]
    d.resize(d.shape[0] + 100, axis=0)
    d[-100:] = np.arange(100) + k
    f.attrs["n"] = d.shape[0]


def _new(f: h5py.File) -> None:
    f.create_dataset("x", shape=(0,), maxshape=(None,), chunks=(256,), dtype="f8",
                     fletcher32=True)


def _journaled(path: str, commits: int) -> tuple[JournaledFile, h5py.File]:
    """A new file written through a journal, ``commits`` appends each flushed and
    committed; returns both still open."""
    jf = JournaledFile(path, "w")
    f = h5py.File(jf, "w")
    _new(f)
    for k in range(commits):
        _append(f, k)
        f.flush()
        jf.commit()
    return jf, f


def test_the_bytes_are_hdf5s_own(tmp_path):
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    jf, f = _journaled(str(a), 30)
    f.close()
    jf.commit()
    jf.close()
    with h5py.File(b, "w") as f:
        _new(f)
        for k in range(30):
            _append(f, k)
            f.flush()
    assert a.read_bytes() == b.read_bytes()
    assert not has_journal(str(a))


def test_writes_not_committed_never_reach_the_disk(tmp_path):
    p = tmp_path / "a.h5"
    jf, f = _journaled(str(p), 3)
    on_disk = p.read_bytes()
    for k in range(3, 40):  # HDF5 writes plenty here, and at its own close
        _append(f, k)
        f.flush()
    f.close()
    jf.close()  # a kill: nothing more committed
    assert p.read_bytes() == on_disk
    with h5py.File(p, "r") as g:
        assert g["x"].shape == (300,) and g.attrs["n"] == 300
        assert g["x"][-1] == 99 + 2


def _cut_short(tmp_path, monkeypatch) -> tuple[str, bytes]:
    """A file whose last commit was killed after its journal, one write into applying it;
    returns the path and the bytes a whole commit gives."""
    p = str(tmp_path / "a.h5")
    jf, f = _journaled(p, 5)
    for k in range(5, 12):
        _append(f, k)
    f.flush()
    whole = tmp_path / "whole.h5"
    shutil.copy(p, whole)
    real = os.pwrite

    def dying(fd, data, off):
        real(fd, data[: len(data) // 2], off)
        raise KeyboardInterrupt  # the process dies half-way through this write

    monkeypatch.setattr(journal.os, "pwrite", dying)
    with pytest.raises(KeyboardInterrupt):
        jf.commit()
    monkeypatch.setattr(journal.os, "pwrite", real)
    # the same commit, whole, for comparison
    jw = JournaledFile(str(whole), "r+")
    jw.dirty, jw.size = {i: bytearray(v) for i, v in jf.dirty.items()}, jf.size
    jw.commit()
    jw.close()
    jf.close()
    return p, whole.read_bytes()


def test_a_reader_reads_a_cut_short_commit_through_its_journal(tmp_path, monkeypatch):
    p, whole = _cut_short(tmp_path, monkeypatch)
    assert has_journal(p) and open(p, "rb").read() != whole
    before = open(p, "rb").read()
    src = open_overlay(p)
    assert isinstance(src, JournaledFile)
    with h5py.File(src, "r") as g:
        assert g["x"].shape == (1200,) and g.attrs["n"] == 1200
        assert g["x"][-1] == 99 + 11
    assert open(p, "rb").read() == before and has_journal(p)  # nothing written


def test_a_writer_redoes_a_cut_short_commit(tmp_path, monkeypatch):
    p, whole = _cut_short(tmp_path, monkeypatch)
    JournaledFile(p, "r+").close()
    assert not has_journal(p)
    assert open(p, "rb").read() == whole


def test_a_damaged_journal_is_one_clear_error(tmp_path, monkeypatch):
    p, _ = _cut_short(tmp_path, monkeypatch)
    jp = journal.journal_path(p)
    blob = bytearray(open(jp, "rb").read())
    blob[100] ^= 0xFF
    open(jp, "wb").write(bytes(blob))
    with pytest.raises(JournalError, match="checksum"):
        JournaledFile(p, "r")


def test_truncation_reads_back_as_zeros(tmp_path):
    p = str(tmp_path / "t.bin")
    jf = JournaledFile(p, "w")
    jf.write(b"\x07" * 10000)
    jf.commit()
    jf.truncate(5000)
    jf.seek(9000)
    jf.write(b"\x01")
    jf.seek(0)
    data = jf.read()
    assert data[:5000] == b"\x07" * 5000 and data[5000:9000] == bytes(4000)
    assert data[9000:] == b"\x01"
    jf.commit()
    jf.close()
    assert open(p, "rb").read() == data


# -- a real run, killed at each system call of its commits ---------------------------------

def _kill_at(scenario, out, syscall: str, n: int) -> None:
    subprocess.run(["strace", "-f", "-o", os.devnull, "-e", f"trace={syscall}", "-e",
                    f"inject={syscall}:signal=KILL:when={n}", sys.executable, "-m",
                    "plaiting.cli", "run", str(scenario), "-o", str(out), "--sim-time", "1.5",
                    "--quiet"], capture_output=True, timeout=300)


def _frames(partial: str) -> int:
    with open_run(partial) as f:  # whole, checksums and attribute digests verified
        return f["frames/time_s"].shape[0]


def _kills(small_scenario, tmp_path, points):
    if shutil.which("strace") is None:
        pytest.skip("strace is not installed")
    out = tmp_path / "k.h5"
    partial = str(out) + ".partial"
    seen = []
    for syscall, n in points:
        for p in (str(out), partial, partial + ".journal", partial + ".new"):
            if os.path.exists(p):
                os.remove(p)
        _kill_at(small_scenario, out, syscall, n)
        if out.exists():
            continue  # the run ended before that call
        if not os.path.exists(partial):  # killed before its first commit: nothing kept
            assert not has_journal(partial)
            seen.append((syscall, n, 0, False))
            continue
        try:
            seen.append((syscall, n, _frames(partial), has_journal(partial)))
        except RunFileError as exc:
            raise AssertionError(f"killed at {syscall} #{n}: {exc.line()}") from None
    return seen


def test_a_run_killed_inside_its_commits_keeps_every_committed_frame(small_scenario, tmp_path):
    # the apply writes (pwrite64) and the journal's rename of the 2nd to 4th commits
    seen = _kills(small_scenario, tmp_path,
                  [("pwrite64", n) for n in (3, 4, 5, 6)] + [("rename", n) for n in (3, 4)])
    if not seen:
        pytest.skip("strace could not stop the run here")
    # a kill while applying a commit leaves its journal, and the reader sees that commit;
    # a later kill never keeps fewer frames
    assert any(j for *_, j in seen) and max(n for _, _, n, _ in seen) >= 1
    for call in ("pwrite64", "rename"):
        kept = [n for c, _, n, _ in seen if c == call]
        assert kept == sorted(kept), seen


@pytest.mark.faults
def test_a_run_killed_at_every_commit_call_keeps_every_committed_frame(small_scenario,
                                                                       tmp_path):
    seen = _kills(small_scenario, tmp_path,
                  [(c, n) for c in ("pwrite64", "write", "rename", "fsync")
                   for n in range(2, 16)])
    assert len(seen) >= 20


def test_random_writes_truncations_and_commits_match_a_plain_buffer(tmp_path):
    # the file object against a bytearray model: what it reads, and what the disk holds
    # after each commit, over random writes, truncations and commits across page edges
    rng = np.random.default_rng(3)
    p = str(tmp_path / "r.bin")
    jf = JournaledFile(p, "w", durable=False)
    model = bytearray()
    for step in range(400):
        op = rng.integers(0, 10)
        if op < 6:  # a write somewhere up to a little past the end
            at = int(rng.integers(0, len(model) + 3 * journal.PAGE))
            data = rng.integers(0, 256, int(rng.integers(1, 3 * journal.PAGE))).astype(
                np.uint8).tobytes()
            if at > len(model):
                model += bytes(at - len(model))
            model[at: at + len(data)] = data
            jf.seek(at)
            jf.write(data)
        elif op < 7:
            size = int(rng.integers(0, len(model) + 1))
            del model[size:]
            jf.truncate(size)
        elif op < 8:
            jf.commit()
            assert open(p, "rb").read() == bytes(model), step
        else:
            at = int(rng.integers(0, len(model) + 1))
            n = int(rng.integers(0, 2 * journal.PAGE))
            jf.seek(at)
            assert jf.read(n) == bytes(model[at: at + n]), step
    jf.commit()
    jf.close()
    assert open(p, "rb").read() == bytes(model)
