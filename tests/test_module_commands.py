"""Every ``python -m plaiting.<module>`` command line takes bad arguments the way ``jbox``
does: one line ``error: ... (prog): see 'prog --help'`` on stderr, exit 2, nothing else."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _commands() -> list[str]:
    """Modules of plaiting with a ``main`` that parses arguments."""
    out = []
    for p in sorted((ROOT / "plaiting").rglob("*.py")):
        text = p.read_text()
        if re.search(r"^def main\(", text, re.M) and "Parser(" in text:
            out.append(".".join(p.relative_to(ROOT).with_suffix("").parts))
    return out


COMMANDS = _commands()


def test_the_module_commands_are_found():
    assert "plaiting.report.variant_effects" in COMMANDS and "plaiting.bench.faults" in COMMANDS
    assert len(COMMANDS) >= 17


def test_no_command_line_parses_with_bare_argparse():
    """Every plaiting module that parses a command line does it with jbox's parser."""
    bare = [str(p.relative_to(ROOT)) for p in sorted((ROOT / "plaiting").rglob("*.py"))
            if "argparse.ArgumentParser(" in p.read_text()]
    assert bare == []


@pytest.mark.parametrize("module", COMMANDS)
def test_an_unknown_option_is_one_line_and_exit_2(module, capsys, monkeypatch):
    import inspect

    main = importlib.import_module(module).main
    monkeypatch.setattr("sys.argv", [module, "--no-such-option"])
    takes_argv = bool(inspect.signature(main).parameters)
    with pytest.raises(SystemExit) as exc:
        main(["--no-such-option"]) if takes_argv else main()
    assert exc.value.code == 2
    out, err = capsys.readouterr()
    assert out == ""
    line = err.strip()
    assert line.startswith("error: ") and "\n" not in line and "--help" in line, line
