"""Framed files: a magic first line, one line of JSON (the header), then a payload whose
length and SHA-256 the header records.

Checkpoints and packed states are written this way: the header can be read and judged
before the payload is trusted (a pickle runs code when it loads, so nothing is unpickled
before the header has matched and the payload's hash has checked out). :func:`read_framed`
reads and checks the frame; what a failure means to the user (which file, what to do) is
the caller's to say, from :class:`FramedError`'s ``kind``.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable


class FramedError(Exception):
    """Why a framed file cannot be used. ``kind``: ``'unreadable'`` (``detail``: the OS
    error's class), ``'magic'`` (not this kind of file, or another version), ``'header'``
    (the JSON line is damaged or not this format's) or ``'damaged'`` (the payload's length or
    checksum differs from the header's)."""

    def __init__(self, kind: str, detail: str = "") -> None:
        super().__init__(f"{kind}{': ' + detail if detail else ''}")
        self.kind, self.detail = kind, detail


def frame(magic: bytes, head: dict, payload: bytes) -> bytes:
    """The bytes of a framed file: ``head`` with the payload's ``nbytes`` and ``sha256``."""
    head = dict(head, nbytes=len(payload), sha256=hashlib.sha256(payload).hexdigest())
    return magic + json.dumps(head, sort_keys=True).encode() + b"\n" + payload


def read_framed(path: str, magic: bytes, max_header: int,
                header_ok: Callable[[dict], bool] = lambda head: True) -> tuple[dict, bytes]:
    """``(header, payload)`` of the framed file at ``path``, both checked; FramedError if
    the file cannot be read, is not ``magic``'s kind, its header (at most ``max_header``
    bytes, a JSON object that ``header_ok`` accepts) is damaged, or its payload is not the
    one the header describes."""
    try:
        with open(path, "rb") as fh:
            got = fh.read(len(magic))
            line = fh.readline(max_header)
            payload = fh.read()
    except OSError as exc:
        raise FramedError("unreadable", exc.__class__.__name__) from None
    if got != magic:
        raise FramedError("magic")
    try:
        head = json.loads(line)
        ok = isinstance(head, dict) and header_ok(head)
    except ValueError:
        ok = False
    if not ok:
        raise FramedError("header")
    if len(payload) != head.get("nbytes") or \
            hashlib.sha256(payload).hexdigest() != head.get("sha256"):
        raise FramedError("damaged")
    return head, payload
