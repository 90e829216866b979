"""A file that changes on disk only at a commit, all of the commit or none: a redo journal.

HDF5 writes a flush as dozens of separate writes (object headers, B-tree nodes, the heap,
the superblock with the file's end of allocation, the chunks). A process killed between two
of them leaves a file whose parts come from two flushes: datasets of different lengths, an
attribute checksum that no longer matches, or structures that point past the superblock's
end of allocation, which HDF5 refuses to open at all (every frame lost, not just the last).

:class:`JournaledFile` is the file object HDF5 writes through instead (h5py's ``fileobj``
driver). Between commits every write lands in memory pages (4 KiB), and reads see them; the
file on disk stays as the last commit left it, whole. :meth:`JournaledFile.commit` then

1. writes the dirty pages and the new size to ``<path>.journal.tmp`` with a SHA-256 of its
   content, fsyncs it and renames it to ``<path>.journal`` (a rename is atomic): from here
   the commit is decided;
2. writes the pages into the file, sets its size and fsyncs it;
3. deletes the journal.

A kill before the rename leaves the old state; after it, the journal holds the new state
whole, and whoever opens the file next redoes it: a writer (:class:`JournaledFile` with
``"r+"``) applies it to the file, a reader (``"r"``) reads through it without writing
anything (:func:`has_journal`, :func:`open_overlay`). Both fsyncs make a commit survive a
machine crash, not only a killed process. A journal that fails its checksum was never
renamed into place by this code: it is damage (:class:`JournalError`).

A failed commit (a full disk) leaves the file at the last commit and the pages in memory,
so a later commit can try again. Peak extra space is the journal: about the bytes the
commit changes. Nothing here knows HDF5; any writer that needs crash-consistent commits
of an in-place file can use it.
"""

from __future__ import annotations

import hashlib
import os
import struct

PAGE = 4096
MAGIC = b"JBXJRNL1"
_HEAD = struct.Struct("<8sQQQ")  # magic, logical size, valid disk bytes (both bytes), pages
_INDEX = struct.Struct("<Q")


class JournalError(OSError):
    """A journal beside a file that cannot be read back whole (damaged)."""


def journal_path(path: str) -> str:
    return os.fspath(path) + ".journal"


def has_journal(path: str) -> bool:
    """Whether ``path`` has a committed journal not yet applied (a kill during a commit)."""
    return os.path.exists(journal_path(path))


def read_journal(path: str) -> tuple[int, int, dict[int, bytes]]:
    """(logical size, valid, {page index: PAGE bytes}) of ``path``'s journal: the file's
    bytes beyond ``valid`` that no page covers are zeros (a truncation in the commit);
    JournalError if it is damaged."""
    jp = journal_path(path)
    with open(jp, "rb") as fh:
        blob = fh.read()
    if len(blob) < _HEAD.size + 32 or hashlib.sha256(blob[:-32]).digest() != blob[-32:]:
        raise JournalError(f"{jp}: the journal fails its checksum (damaged)")
    magic, size, valid, n = _HEAD.unpack_from(blob, 0)
    if magic != MAGIC or len(blob) != _HEAD.size + n * (_INDEX.size + PAGE) + 32:
        raise JournalError(f"{jp}: not a journal of this format (damaged)")
    pages, off = {}, _HEAD.size
    for _ in range(n):
        (i,) = _INDEX.unpack_from(blob, off)
        off += _INDEX.size
        pages[i] = blob[off: off + PAGE]
        off += PAGE
    return size, valid, pages


class JournaledFile:
    """A binary file object for h5py's ``fileobj`` driver (module docstring).

    ``mode``: ``"w"`` (create or truncate; a leftover journal is dropped), ``"r+"`` (an
    existing file; a leftover journal is applied first) or ``"r"`` (read-only; a leftover
    journal is read through, never applied). ``durable``: fsync at each commit.
    """

    def __init__(self, path: str, mode: str = "r+", *, durable: bool = True) -> None:
        if mode not in ("r", "r+", "w"):
            raise ValueError(f"mode {mode!r}: give 'r', 'r+' or 'w'")
        self.path, self.mode, self.durable = os.fspath(path), mode, durable
        flags = {"r": os.O_RDONLY, "r+": os.O_RDWR, "w": os.O_RDWR | os.O_CREAT | os.O_TRUNC}
        if mode == "w" and has_journal(self.path):
            os.unlink(journal_path(self.path))
        self.fd = os.open(self.path, flags[mode], 0o644)
        self.pos = 0
        self.dirty: dict[int, bytearray] = {}
        self.disk_size = os.fstat(self.fd).st_size
        self.valid = self.disk_size  # disk bytes beyond this read as zeros (a truncation)
        self.size = self.disk_size  # logical size
        if mode != "w" and has_journal(self.path):
            size, valid, pages = read_journal(self.path)
            self.dirty = {i: bytearray(p) for i, p in pages.items()}
            self.size = size
            self.valid = min(self.valid, valid, size)
            if mode == "r+":
                self._apply()
                os.unlink(journal_path(self.path))
                self.dirty.clear()

    # -- the file-object protocol h5py uses ---------------------------------------------
    def seekable(self) -> bool:
        return True

    def readable(self) -> bool:
        return True

    def writable(self) -> bool:
        return self.mode != "r"

    def seek(self, offset: int, whence: int = 0) -> int:
        base = {0: 0, 1: self.pos, 2: self.size}[whence]
        self.pos = base + offset
        return self.pos

    def tell(self) -> int:
        return self.pos

    def _disk(self, start: int, n: int) -> bytes:
        """n bytes of the file on disk from ``start``, zeros past its valid end."""
        have = max(0, min(n, self.valid - start))
        b = os.pread(self.fd, have, start) if have > 0 else b""
        return b + bytes(n - len(b))

    def _page(self, i: int) -> bytearray:
        p = self.dirty.get(i)
        if p is None:
            p = self.dirty[i] = bytearray(self._disk(i * PAGE, PAGE))
        return p

    def readinto(self, buf) -> int:
        mv = memoryview(buf).cast("B")
        n = max(0, min(len(mv), self.size - self.pos))
        done = 0
        while done < n:
            at = self.pos + done
            i, o = divmod(at, PAGE)
            k = min(PAGE - o, n - done)
            p = self.dirty.get(i)
            if p is not None:
                mv[done: done + k] = p[o: o + k]
            else:  # a run of clean pages: one read
                j = i + 1
                while j * PAGE < at + (n - done) and j not in self.dirty:
                    j += 1
                k = min(j * PAGE - at, n - done)
                mv[done: done + k] = self._disk(at, k)
            done += k
        self.pos += n
        return n

    def read(self, n: int = -1) -> bytes:
        n = self.size - self.pos if n is None or n < 0 else n
        b = bytearray(max(0, min(n, self.size - self.pos)))
        self.readinto(b)
        return bytes(b)

    def write(self, data) -> int:
        if self.mode == "r":
            raise OSError(f"{self.path}: opened read-only")
        mv = memoryview(data).cast("B")
        n, done = len(mv), 0
        while done < n:
            i, o = divmod(self.pos + done, PAGE)
            k = min(PAGE - o, n - done)
            self._page(i)[o: o + k] = mv[done: done + k]
            done += k
        self.pos += n
        self.size = max(self.size, self.pos)
        return n

    def truncate(self, size: int | None = None) -> int:
        size = self.pos if size is None else int(size)
        if size < self.size:
            for i in [i for i in self.dirty if i * PAGE >= size]:
                del self.dirty[i]
            i, o = divmod(size, PAGE)
            if o and (i in self.dirty or i * PAGE < self.valid):
                self._page(i)[o:] = bytes(PAGE - o)
            self.valid = min(self.valid, size)
        self.size = size
        return size

    def flush(self) -> None:
        """HDF5's flush: nothing reaches the disk until :meth:`commit`."""

    # -- commits --------------------------------------------------------------------------
    def pending(self) -> bool:
        """Whether anything changed since the last commit."""
        return bool(self.dirty) or self.size != self.disk_size

    def commit(self) -> None:
        """Put everything written since the last commit on disk, whole (module docstring)."""
        if self.mode == "r" or not self.pending():
            return
        pages = sorted(i for i in self.dirty if i * PAGE < self.size)
        parts = [_HEAD.pack(MAGIC, self.size, self.valid, len(pages))]
        for i in pages:
            parts += [_INDEX.pack(i), self.dirty[i]]
        blob = b"".join(parts)
        tmp = journal_path(self.path) + ".tmp"
        try:
            with open(tmp, "wb") as fh:
                fh.write(blob + hashlib.sha256(blob).digest())
                fh.flush()
                if self.durable:
                    os.fsync(fh.fileno())
            os.replace(tmp, journal_path(self.path))
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
        self._apply()
        os.unlink(journal_path(self.path))
        self.dirty.clear()

    def _apply(self) -> None:
        if self.size < self.disk_size or self.valid < self.disk_size:
            os.ftruncate(self.fd, min(self.size, self.valid))
        pages = sorted(i for i in self.dirty if i * PAGE < self.size)
        k = 0
        while k < len(pages):  # one write per run of consecutive pages
            j = k + 1
            while j < len(pages) and pages[j] == pages[j - 1] + 1:
                j += 1
            start = pages[k] * PAGE
            run = b"".join(self.dirty[i] for i in pages[k:j])[: self.size - start]
            os.pwrite(self.fd, run, start)
            k = j
        if os.fstat(self.fd).st_size != self.size:
            os.ftruncate(self.fd, self.size)
        if self.durable:
            os.fsync(self.fd)
        self.disk_size = self.valid = self.size

    def rename(self, new_path: str) -> None:
        """Move the file (committed, so no journal) to ``new_path`` (atomic, replacing it);
        e.g. a file first committed under a temporary name, so that no reader ever finds it
        before its first commit."""
        if self.pending() or has_journal(self.path):
            raise OSError(f"{self.path}: commit before moving it")
        os.replace(self.path, new_path)
        self.path = os.fspath(new_path)

    def close(self) -> None:
        """Close the descriptor; what was not committed is dropped."""
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1

    @property
    def closed(self) -> bool:
        return self.fd < 0


def open_overlay(path: str):
    """``path`` opened read-only for h5py: the file itself, or, where a commit was cut short
    (a journal beside it), a :class:`JournaledFile` that reads through the journal."""
    return JournaledFile(path, "r") if has_journal(path) else path
