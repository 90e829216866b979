"""Run files name the code and libraries that made them."""

from __future__ import annotations

import tomllib
from importlib import metadata
from pathlib import Path

from plaiting import provenance

ROOT = Path(__file__).resolve().parent.parent


def _requirements() -> list[str]:
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    return [d.split(">")[0].split("=")[0].split("[")[0].split("<")[0].strip() for d in deps]


def test_versions_cover_every_requirement_with_its_installed_version():
    v = provenance.versions(["jbox", "run", "x.toml"])
    for name in _requirements():
        assert v[name.lower()] == metadata.version(name)
    for key in ("jbox", "python", "platform", "created_utc", "git_commit"):
        assert v[key] is not None
    assert v["command_line"] == "jbox run x.toml"


def test_git_commit_of_a_checkout():
    c = provenance.git_commit()
    if (ROOT / ".git").exists():
        assert c is not None and len(c.split("+")[0]) == 40
    assert provenance.version_line().startswith(f"jbox {provenance.jbox_version()}")


def test_a_changed_ledger_leaves_the_code_clean_and_a_changed_module_does_not(
        tmp_path, monkeypatch):
    """A sweep commits its ledger (results/) as runs finish: that data is not the code, so
    the commit stays clean; an edited tracked module makes it ``+dirty``."""
    import subprocess

    import plaiting.provenance as prov

    def git(*a):
        subprocess.run(["git", "-C", str(tmp_path), *a], check=True, capture_output=True)

    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "e.json").write_text("{}")
    (tmp_path / "m.py").write_text("x = 1\n")
    git("init", "-q")
    git("-c", "user.email=t@t", "-c", "user.name=t", "add", ".")
    git("-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qm", "one")
    monkeypatch.setattr(prov, "_ROOT", tmp_path)
    prov.git_commit.cache_clear()
    try:
        (tmp_path / "results" / "e.json").write_text('{"a": 1}')
        clean = prov.git_commit()
        prov.git_commit.cache_clear()
        (tmp_path / "m.py").write_text("x = 2\n")
        dirty = prov.git_commit()
    finally:
        prov.git_commit.cache_clear()
    assert clean and not clean.endswith("+dirty")
    assert dirty == clean + "+dirty"
