"""Framed files (dem.io.framed): magic, a JSON header, a payload its header checks."""

from __future__ import annotations

import pytest

from dem.io.framed import FramedError, frame, read_framed

MAGIC = b"TESTFRAME 1\n"


def test_round_trip_and_every_kind_of_damage(tmp_path):
    p = tmp_path / "f.bin"
    p.write_bytes(frame(MAGIC, {"format": 1}, b"payload"))
    head, payload = read_framed(str(p), MAGIC, 1 << 10, lambda h: h.get("format") == 1)
    assert payload == b"payload" and head["nbytes"] == 7
    cases = {
        "magic": b"OTHER 1\n" + p.read_bytes()[len(MAGIC):],
        "header": MAGIC + b"{not json\n" + b"payload",
        "damaged": p.read_bytes()[:-1] + b"P",
    }
    for kind, data in cases.items():
        p.write_bytes(data)
        with pytest.raises(FramedError) as exc:
            read_framed(str(p), MAGIC, 1 << 10)
        assert exc.value.kind == kind
    p.write_bytes(frame(MAGIC, {"format": 2}, b"x"))
    with pytest.raises(FramedError, match="header"):
        read_framed(str(p), MAGIC, 1 << 10, lambda h: h.get("format") == 1)
    with pytest.raises(FramedError) as exc:
        read_framed(str(tmp_path / "none"), MAGIC, 1 << 10)
    assert exc.value.kind == "unreadable" and exc.value.detail == "FileNotFoundError"
