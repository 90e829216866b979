"""What the fault scripts share: the table of cases (:func:`record`) and ways to run a
``jbox`` command (a subprocess, or in this process)."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from pathlib import Path

from plaiting.cli import main as jbox_main

ROOT = Path(__file__).resolve().parents[2]

ROWS: list[tuple[str, str, bool, str]] = []


def record(family: str, case: str, ok: bool, note: str = "") -> None:
    ROWS.append((family, case, bool(ok), note))
    print(f"  {'ok ' if ok else 'BAD'} {family}: {case} {note}", file=sys.stderr, flush=True)


def jbox(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "plaiting.cli", *args], capture_output=True,
                          text=True, timeout=timeout, env=env)


def popen(*args: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "plaiting.cli", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def inproc(*args: str) -> tuple[int, str, str]:
    """``jbox ARGS`` in this process (fast); returns (rc, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = jbox_main(list(args))
        except SystemExit as exc:
            rc = exc.code if isinstance(exc.code, int) else 1
        except Exception as exc:  # a traceback is a failure to handle
            rc = f"raised {exc.__class__.__name__}"
    return rc, out.getvalue(), err.getvalue()


def one_line(err: str) -> bool:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    return len(lines) == 1 and "Traceback" not in err and len(lines[0]) < 400


