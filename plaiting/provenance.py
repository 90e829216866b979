"""What made a run: jbox's version, the git commit of a checkout, every library it needs.

:func:`versions` is stored in every run file (the ``versions`` attribute, JSON) so a number
can be traced back to the code and libraries that made it. The library list is not picked by
hand: it is jbox's own requirements, read from the installed package's metadata (or from
``pyproject.toml`` when run from a checkout that is not installed), each resolved with
:mod:`importlib.metadata`. Python, the platform, the command line and the time are added.
"""

from __future__ import annotations

import functools
import platform
import re
import subprocess
import sys
import tomllib
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

DIST = "jbox"
_ROOT = Path(__file__).resolve().parent.parent  # the checkout, when run from one
# named even where no requirement metadata can be found (a bare source tree)
_ALWAYS = ("pymunk", "numpy", "h5py")
COMMAND_LINE: str | None = None  # set by the command line: 'jbox run ...'; else sys.argv


def _requirement_names() -> list[str]:
    """Distribution names jbox requires (extras and markers dropped), installed or not."""
    reqs: list[str] = []
    try:
        reqs = list(metadata.requires(DIST) or [])
    except metadata.PackageNotFoundError:
        pass
    if not reqs and (_ROOT / "pyproject.toml").exists():
        reqs = tomllib.loads((_ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    names = []
    for r in reqs:
        if "extra ==" in r:  # an optional extra (tests): not needed to run
            continue
        m = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", r)
        if m and m.group(1) not in names:
            names.append(m.group(1))
    return names


def jbox_version() -> str:
    """The installed jbox version, else the checkout's pyproject version, else 'unknown'."""
    try:
        return metadata.version(DIST)
    except metadata.PackageNotFoundError:
        pass
    try:
        return tomllib.loads((_ROOT / "pyproject.toml").read_text())["project"]["version"]
    except (OSError, KeyError, tomllib.TOMLDecodeError):
        return "unknown"


#: tracked folders that hold data jbox writes, not code: a change there leaves the code clean
DATA_DIRS = ("results",)


@functools.cache
def git_commit() -> str | None:
    """``<sha>`` (``+dirty`` when tracked files of the code differ) of the checkout jbox runs
    from, else None (an installed wheel, or no git). The results ledgers (:data:`DATA_DIRS`)
    do not count: a sweep commits them as its runs finish, and its later runs' code is the
    same."""
    if not (_ROOT / ".git").exists():
        return None
    try:
        sha = subprocess.run(["git", "-C", str(_ROOT), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(_ROOT), "status", "--porcelain",
                                "--untracked-files=no", "--", ".",
                                *(f":(exclude){d}" for d in DATA_DIRS)],
                               capture_output=True, text=True, timeout=5,
                               check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return sha + ("+dirty" if dirty else "") if sha else None


@functools.cache
def library_versions() -> dict[str, str]:
    """{distribution: version} for every requirement of jbox (``'not installed'`` if absent)."""
    out = {}
    for name in (*_requirement_names(), *_ALWAYS):
        key = name.lower()
        if key in out:
            continue
        try:
            out[key] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[key] = "not installed"
    return out


def versions(argv: list[str] | None = None) -> dict:
    """Everything stored as a run file's ``versions``: jbox, git_commit, each library,
    python, platform, command_line (``argv``; default the ``jbox`` command that runs, else
    ``sys.argv``), created_utc."""
    if argv is None and COMMAND_LINE is not None:
        argv = [COMMAND_LINE]
    v = {"jbox": jbox_version(), "git_commit": git_commit() or "",
         **library_versions(),
         "python": platform.python_version(),
         "platform": platform.platform(),
         "command_line": " ".join(argv if argv is not None else sys.argv),
         "created_utc": datetime.now(UTC).isoformat(timespec="seconds")}
    return v


def version_line() -> str:
    """What ``jbox --version`` prints: jbox's version, the commit, python and the solver."""
    commit = git_commit()
    libs = library_versions()
    where = f" (git {commit[:12]}{'+dirty' if commit.endswith('+dirty') else ''})" \
        if commit else ""
    return (f"jbox {jbox_version()}{where}; python {platform.python_version()}, "
            f"pymunk {libs.get('pymunk')}, numpy {libs.get('numpy')}, "
            f"numba {libs.get('numba')}, pydantic {libs.get('pydantic')}")
