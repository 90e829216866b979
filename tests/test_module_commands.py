"""Every ``python -m plaiting.<module>`` command line takes bad arguments the way ``jbox``
does: one line ``error: ... (prog): see 'prog --help'`` on stderr, exit 2, nothing else."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _commands() -> list[str]:
    """Modules of plaiting with a ``main(argv=None)`` that parses arguments."""
    out = []
    for p in sorted((ROOT / "plaiting").rglob("*.py")):
        text = p.read_text()
        if re.search(r"^def main\(argv", text, re.M) and "Parser(" in text:
            out.append(".".join(p.relative_to(ROOT).with_suffix("").parts))
    return out


COMMANDS = _commands()


def test_the_module_commands_are_found():
    assert "plaiting.report.variant_effects" in COMMANDS and len(COMMANDS) >= 15


@pytest.mark.parametrize("module", COMMANDS)
def test_an_unknown_option_is_one_line_and_exit_2(module, capsys):
    main = importlib.import_module(module).main
    with pytest.raises(SystemExit) as exc:
        main(["--no-such-option"])
    assert exc.value.code == 2
    out, err = capsys.readouterr()
    assert out == ""
    line = err.strip()
    assert line.startswith("error: ") and "\n" not in line and "--help" in line, line
