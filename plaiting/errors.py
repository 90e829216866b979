"""User-facing errors: one line, what went wrong, where, and how to fix it.

Every error a user can cause (a bad scenario, a missing file, an output that exists) is a
:class:`InputError`; the command line prints ``error: <what> (<where>): <how to fix>`` and
exits 2 without a traceback. A run that becomes unstable raises :class:`StabilityError`
(exit 1), naming the guard, the step and a remedy.
"""

from __future__ import annotations

import difflib

from dem.guards import StabilityError

__all__ = ["InputError", "StabilityError", "nearest"]


class InputError(Exception):
    """Bad input: exit code 2, no output touched."""

    def __init__(self, what: str, where: str, fix: str) -> None:
        self.what, self.where, self.fix = what, where, fix
        super().__init__(self.line())

    def line(self) -> str:
        where = f" ({self.where})" if self.where else ""
        return f"error: {self.what}{where}: {self.fix}"


def nearest(name: str, candidates: list[str]) -> str:
    """A 'did you mean' hint for ``name`` among ``candidates`` (or the list when none is close)."""
    close = difflib.get_close_matches(name, candidates, n=1, cutoff=0.5)
    if close:
        return f"did you mean '{close[0]}'?"
    return "valid names: " + ", ".join(sorted(candidates))
