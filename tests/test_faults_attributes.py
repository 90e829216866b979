"""The attribute checksums cannot be switched off, and a promised dataset that is missing is
damage: every reader (analyse, record, report) refuses such a file in one line, exit 2.

Schema 3 files cover every attribute (``attrs_sha256``) and name what they hold
(``series_names``, ``with_contacts``, ``tables``); schema 2 and 1 files, written before,
still read: here they are made from a fresh run file as those writers left them (no
``attrs_sha256``, no promise attributes, ``meta_sha256`` over the fixed attributes only;
schema 1: no checksums at all).
"""

from __future__ import annotations

import json
import shutil

import h5py
import pytest

from plaiting.cli import main
from tests.conftest import as_schema, reseal


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("error: ")
    return lines[0]


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    from tests.conftest import SMALL

    d = tmp_path_factory.mktemp("attrs")
    (d / "small.toml").write_text(SMALL)
    assert main(["run", str(d / "small.toml"), "-o", str(d / "good.h5"), "--sim-time", "0.6",
                 "--quiet"]) == 0
    return d / "good.h5"


def _copy(good, tmp_path, schema: int = 3, edit=None, seal: bool = False):
    p = tmp_path / "f.h5"
    shutil.copyfile(good, p)
    with h5py.File(p, "r+") as f:
        if schema != 3:
            as_schema(f, schema)
        if edit is not None:
            edit(f)
        if seal:
            reseal(f)
    return p


def _refused_by_every_reader(p, tmp_path, capsys, *expect) -> str:
    line = ""
    for argv, out in ((["analyse", str(p)], None),
                      (["record", str(p), "-o", str(tmp_path / "x.rrd")], tmp_path / "x.rrd"),
                      (["report", str(p), "-o", str(tmp_path / "rep")], tmp_path / "rep")):
        assert main(argv) == 2, argv
        line = _one_line(capsys.readouterr().err)
        assert f"{p} is not a readable jbox run file (" in line, line
        for e in expect:
            assert e in line, line
        assert out is None or not out.exists()
    return line


def _set(name, value):
    return lambda f: f.attrs.__setitem__(name, value)


def _del(name):
    return lambda f: f.attrs.__delitem__(name)


EDITS = {  # schema 3: every attribute a command reports is covered
    "meta_sha256 deleted": (_del("meta_sha256"), "meta_sha256 is missing"),
    "attrs_sha256 deleted": (_del("attrs_sha256"), "attrs_sha256 is missing"),
    "status edited": (_set("status", "interrupted"), "checksum"),
    "steps edited": (_set("steps", 99999), "checksum"),
    "wall_s edited": (_set("wall_s", -5.0), "checksum"),
    "stop_reason edited": (_set("stop_reason", "fine"), "checksum"),
    "guards edited": (_set("guards", "{}"), "checksum"),
    "series_names edited": (_set("series_names", '["time_s"]'), "checksum"),
    "wall part_index edited": (lambda f: f["geometry/walls/bend_outer"].attrs.__setitem__(
        "part_index", 0), "checksum"),
    "stored scenario edited": (lambda f: f.attrs.__setitem__("scenario_toml", f.attrs[
        "scenario_toml"].replace("period_s = 2.0", "period_s = 3.0")), "checksum"),
}


@pytest.mark.parametrize("case", list(EDITS))
def test_schema3_edited_or_unsealed_attribute_is_damage(good, tmp_path, capsys, case):
    edit, expect = EDITS[case]
    p = _copy(good, tmp_path, edit=edit)
    _refused_by_every_reader(p, tmp_path, capsys, expect)


SEALED = {  # resealed edits: the values themselves must still be what a writer writes
    "guards not JSON": (_set("guards", "{not json"), "'guards' is not JSON"),
    "guards a list": (_set("guards", "[1, 2]"), "'guards' is not JSON"),
    "versions not JSON": (_set("versions", "jbox 1.0"), "'versions' is not JSON"),
    "steps negative": (_set("steps", -5), "'steps' is not a count"),
    "steps text": (_set("steps", "many"), "'steps' is not a count"),
    "wall_s negative": (_set("wall_s", -5.0), "'wall_s' is not a duration"),
    "wall_s NaN": (_set("wall_s", float("nan")), "'wall_s' is not a duration"),
    "status unknown": (_set("status", "great"), "'status' is 'great'"),
}


@pytest.mark.parametrize("schema", [3, 2])
@pytest.mark.parametrize("case", list(SEALED))
def test_attribute_values_a_writer_never_writes_are_one_line(good, tmp_path, capsys, case,
                                                             schema):
    edit, expect = SEALED[case]
    p = _copy(good, tmp_path, schema, edit=edit, seal=True)
    _refused_by_every_reader(p, tmp_path, capsys, expect)


@pytest.mark.parametrize("schema", [3, 2])
@pytest.mark.parametrize("name", ["pull_force_N", "n_segments", "arm_x_m"])
def test_a_missing_promised_series_is_damage(good, tmp_path, capsys, schema, name):
    p = _copy(good, tmp_path, schema, edit=lambda f: f.__delitem__(f"series/{name}"))
    assert main(["analyse", str(p)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert f"dataset /series/{name} is missing (the file is damaged)" in line, line
    assert main(["report", str(p), "-o", str(tmp_path / "rep")]) == 2
    assert "is missing" in _one_line(capsys.readouterr().err)
    assert not (tmp_path / "rep").exists()


def test_schema3_names_every_series_and_each_must_be_there(good, tmp_path, capsys):
    with h5py.File(good) as f:
        names = json.loads(f.attrs["series_names"])
        assert set(names) == set(f["series"])
    p = _copy(good, tmp_path, edit=lambda f: f.__delitem__("series/emitted_m"))
    _refused_by_every_reader(p, tmp_path, capsys, "/series/emitted_m is missing")


def test_missing_contacts_and_tables_are_damage(good, tmp_path, capsys):
    p = _copy(good, tmp_path, edit=lambda f: f.attrs.__setitem__("with_contacts", True),
              seal=True)
    _refused_by_every_reader(p, tmp_path, capsys, "/contacts is missing")
    p = _copy(good, tmp_path, edit=lambda f: f.attrs.__setitem__(
        "tables", json.dumps({"level_control": ["time_s", "level_m"]})), seal=True)
    _refused_by_every_reader(p, tmp_path, capsys, "/level_control/time_s is missing")


def test_schema2_without_its_checksum_is_damage(good, tmp_path, capsys):
    p = _copy(good, tmp_path, 2, edit=_del("meta_sha256"))
    _refused_by_every_reader(p, tmp_path, capsys, "meta_sha256 is missing")


def test_schema2_edited_scenario_fails_its_checksum(good, tmp_path, capsys):
    p = _copy(good, tmp_path, 2, edit=EDITS["stored scenario edited"][0])
    _refused_by_every_reader(p, tmp_path, capsys, "checksum")


@pytest.mark.parametrize("schema", [1, 2])
def test_older_schemas_still_read_with_the_same_numbers(good, tmp_path, capsys, schema):
    assert main(["analyse", str(good), "--json"]) == 0
    want = json.loads(capsys.readouterr().out)
    p = _copy(good, tmp_path, schema)
    assert main(["analyse", str(p), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    for d in (want, got):
        d.pop("analysis_info", None)
    assert got == want
    assert main(["record", str(p), "-o", str(tmp_path / "x.rrd"), "--quiet"]) == 0
