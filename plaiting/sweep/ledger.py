"""The results ledger: one small JSON entry per finished run, in a folder meant to be committed.

A sweep's run files are large and live where they are made; its ledger (``results/<sweep>/``
for the shipped sweeps, from the sweep file's ``ledger`` key; ``--ledger DIR``; else
``OUT/ledger``) holds what they gave (:mod:`plaiting.sweep.entry`), so a sweep can be stopped,
moved to another machine and restarted, and reported, with the run files gone::

    LEDGER/<run name>.json   one entry per finished run (its sweep point and seed)
    LEDGER/sweep.json        the plan that last wrote here: sweep text, parameters, and every
                             planned run with its scenario digest

Every file is written to a temporary name in the same folder, flushed to disk and renamed
(:func:`write_json_atomic`), so a kill at any moment leaves the old file or the new one, never
a part; a temporary left by a kill is never read, and the next write of that file removes it
once it is ``STALE_TMP_S`` old.

:func:`classify` compares a plan with the ledger and the sweep folder, run by run, without
running anything (``jbox sweep --check`` prints it):

A run is the same run when its scenario digest, seed and start state digest (for a run
started from a packed state) all match the plan's (:func:`identity_of`).

- ``valid``: an entry with the planned scenario digest and seed, made by code with this
  code's trajectory fingerprint: skipped, even when its run file is gone;
- ``stale``: such an entry, but its fingerprint differs from this code's (or is unknown): the
  code now gives other trajectories; redone unless the sweep is told to keep stale entries;
- ``recorded``: no entry, but a complete run file (or one a stability guard stopped: its
  outcome) with the planned digest and seed: entered from the file (analysed, not run
  again);
- ``differs``: an entry or a complete run file under the run's name holds another scenario or
  seed: the sweep refuses, naming the runs, unless told to redo them;
- ``missing``: nothing usable (no entry, an unreadable entry, or a run file that is not
  complete): run.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from dem.io.atomic import remove_temporaries, write_bytes_atomic
from plaiting.sweep.entry import LEDGER_VERSION, canonical_digest, done_run, run_identity
from plaiting.sweep.plan import setting_names

PLAN_FILE = "sweep.json"
STALE_TMP_S = 600.0  # a temporary older than this is a killed writer's
STATES = ("valid", "stale", "recorded", "differs", "missing")


def write_json_atomic(path: Path, obj) -> None:
    """Write ``obj`` as JSON to ``path`` atomically (:func:`dem.io.atomic.write_bytes_atomic`).

    A failure (full disk, a kill) leaves ``path`` as it was and, short of a kill, no
    temporary behind; a killed writer's temporary is removed by a later write once old.
    """
    from plaiting.jsonsafe import json_safe

    data = json.dumps(json_safe(obj), indent=1, sort_keys=False).encode() + b"\n"
    write_bytes_atomic(path, data)
    remove_temporaries(path, STALE_TMP_S)  # a killed writer's, not a live one's


def entry_path(ledger: Path, name: str) -> Path:
    return Path(ledger) / f"{name}.json"


def read_entry(path: Path) -> tuple[dict | None, str]:
    """(entry, '') or (None, why): missing, not JSON, or not a ledger entry of this version."""
    p = Path(path)
    if not p.is_file():
        return None, "no entry"
    try:
        e = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        return None, f"unreadable entry ({type(exc).__name__})"
    if not isinstance(e, dict) or e.get("ledger_version") != LEDGER_VERSION:
        return None, "not a ledger entry of this version"
    for key in ("name", "seed", "scenario_sha256", "metrics", "series"):
        if key not in e:
            return None, f"entry has no '{key}'"
    return e, ""


def write_entry(ledger: Path, entry: dict) -> Path:
    p = entry_path(ledger, entry["name"])
    write_json_atomic(p, entry)
    return p


def plan_info(plan, ledger: str, *, in_ledger: bool) -> dict:
    """What ``sweep.json`` says of a plan: the same in the sweep folder and in the ledger,
    where ``ledger_version`` marks the folder as a ledger. ``ledger``: the ledger's path
    relative to the folder the file is in (so both can be moved together)."""
    # the base as the sweep file names it (relative to the sweep file's folder), so the
    # committed ledger holds no path of the machine that ran it
    base = os.path.relpath(os.path.abspath(plan.base), os.path.dirname(os.path.abspath(
        plan.path)))
    info = {"sweep_file": str(plan.path), "sweep_name": plan.path.stem, "base": base,
            "sweep_toml": plan.text, "parameters": plan.param_keys,
            "seeds": plan.sweep.seed_list, "mode": plan.sweep.mode,
            "analyses": plan.sweep.analyses, "set": plan.sweep.set,
            "runs": [{"index": r.index, "name": r.name, "seed": r.seed, "params": r.params,
                      "scenario_sha256": r.scenario_sha256,
                      # the same run across versions that add keys at their defaults
                      "scenario_canonical_sha256": canonical_digest(r.scenario_toml)
                      if r.scenario_toml else "",
                      "start_state_sha256": r.start_state_sha256} for r in plan.runs]}
    names = setting_names(plan)
    if names:  # what the reports call each setting
        info["settings"] = names
    info["ledger"] = ledger
    if in_ledger:
        info["ledger_version"] = LEDGER_VERSION
    return info


def is_ledger(d: Path) -> bool:
    """Whether folder ``d`` is a ledger (its ``sweep.json`` says so)."""
    try:
        info = json.loads((Path(d) / PLAN_FILE).read_text())
    except (OSError, ValueError):
        return False
    return isinstance(info, dict) and info.get("ledger_version") is not None


def find_ledger(d: Path) -> Path | None:
    """The ledger a folder stands for: itself, the one its ``sweep.json`` names (a sweep
    folder), or its ``ledger/`` subfolder; None when there is none."""
    d = Path(d)
    if is_ledger(d):
        return d.resolve()
    try:
        info = json.loads((d / PLAN_FILE).read_text())
        named = d / info["ledger"] if isinstance(info, dict) and info.get("ledger") else None
    except (OSError, ValueError, TypeError):
        named = None
    for cand in ([named] if named else []) + [d / "ledger"]:
        if cand.is_dir() and is_ledger(cand):
            return cand.resolve()
    return None


def read_ledger(ledger: Path) -> tuple[dict, dict[str, dict], dict[str, str]]:
    """(plan info, {name: entry}, {file name: why unreadable}) of a ledger folder; entries
    not in the plan are returned too (the caller says what to do with them)."""
    ledger = Path(ledger)
    try:
        info = json.loads((ledger / PLAN_FILE).read_text())
    except (OSError, ValueError):
        info = {}
    entries, bad = {}, {}
    for p in sorted(ledger.glob("*.json")):
        if p.name == PLAN_FILE:
            continue
        e, why = read_entry(p)
        if e is None:
            bad[p.name] = why
        else:
            entries[e["name"]] = e
    return info, entries, bad


@dataclass(frozen=True)
class Verdict:
    """What the ledger and the sweep folder hold for one planned run."""

    name: str
    state: str  # one of STATES
    why: str  # a short phrase for the listing


def classify(plan, ledger: Path, out_dir: Path | None, fingerprint: str) -> list[Verdict]:
    """One :class:`Verdict` per run of ``plan`` (see the module docstring); reads only."""
    return [classify_one(spec, ledger, out_dir, fingerprint) for spec in plan.runs]


def classify_one(spec, ledger: Path, out_dir: Path | None, fingerprint: str) -> Verdict:
    """The :class:`Verdict` of one planned run (a :class:`~plaiting.sweep.plan.RunSpec` with
    its digests) against ``ledger`` and the run file in ``out_dir``; reads only. A sweep's
    task asks again when it starts, since a run may have finished since the plan was made."""
    want = identity_of(spec.scenario_sha256, spec.seed, spec.start_state_sha256)
    e, why_e = read_entry(entry_path(ledger, spec.name))
    ident = run_identity(Path(out_dir) / f"{spec.name}.h5") if out_dir else None
    file_done = done_run(ident)  # complete, or stopped by a guard: its outcome
    file_id = identity_of(ident["scenario_sha256"], ident["seed"],
                          ident["start_state_sha256"]) if file_done else None
    entry_id = identity_of(e["scenario_sha256"], e["seed"],
                           e.get("start_state_sha256", "")) if e is not None else None
    if e is not None and entry_id != want:
        # the entry's text, or its run file's when it holds the same scenario text
        text = e.get("scenario_toml") or (
            ident["scenario_toml"] if file_done and file_id[0] == entry_id[0] else "")
        if not _same_modulo_defaults(entry_id, want, text, spec.scenario_toml):
            return Verdict(spec.name, "differs",
                           f"its ledger entry ran {_what_differs(entry_id, want)}")
    if file_done and file_id != want and not _same_modulo_defaults(
            file_id, want, ident["scenario_toml"], spec.scenario_toml):
        return Verdict(spec.name, "differs", f"its run file ran {_what_differs(file_id, want)}")
    if e is not None and e.get("fingerprint") == fingerprint:
        return Verdict(spec.name, "valid", "entry matches" + (
            " (run file gone)" if ident is None else ""))
    if e is not None:
        note = e.get("fingerprint_note") or (
            f"made by code with fingerprint {e.get('fingerprint')}, this code has "
            f"{fingerprint}")
        return Verdict(spec.name, "stale", note)
    if file_done:
        return Verdict(spec.name, "recorded", f"{ident['status']} run file, no entry yet"
                       + (f" ({why_e})" if why_e != "no entry" else ""))
    state = ident["status"] if ident else "no run file"
    return Verdict(spec.name, "missing", f"{why_e}; {state}")


def identity_of(scenario_sha256: str, seed, start_state_sha256: str = "") -> tuple:
    """What two runs must share to be the same run: scenario text, seed, start state."""
    return (scenario_sha256, None if seed is None else int(seed), start_state_sha256 or "")


def _same_modulo_defaults(have: tuple, want: tuple, have_text: str, want_text: str) -> bool:
    """The same run although the scenario digests differ: same seed and start state, and
    texts that differ only by keys one version lacks, at their defaults (a sweep goes on
    across a code change that added keys)."""
    from plaiting.scenario_stored import scenario_difference

    return (have[1:] == want[1:] and bool(have_text) and bool(want_text)
            and scenario_difference(have_text, want_text) is None)


def _what_differs(have: tuple, want: tuple) -> str:
    return ("another scenario" if have[0] != want[0] else "another seed" if have[1] != want[1]
            else "from another start state")


def check_lines(verdicts: list[Verdict], ledger: Path) -> list[str]:
    """The listing ``jbox sweep --check`` prints: one line per run, then the counts."""
    lines = [f"ledger {ledger}"]
    width = max((len(v.name) for v in verdicts), default=0)
    for v in verdicts:
        lines.append(f"  {v.state:<8}  {v.name:<{width}}  {v.why}")
    counts = {s: sum(v.state == s for v in verdicts) for s in STATES}
    lines.append(f"{len(verdicts)} runs: " + ", ".join(f"{n} {s}" for s, n in counts.items()
                                                        if n))
    return lines


__all__ = ["identity_of", "write_json_atomic", "write_entry", "read_entry", "read_ledger",
           "entry_path", "classify", "classify_one", "check_lines", "plan_info", "find_ledger",
           "is_ledger", "Verdict", "STATES", "PLAN_FILE"]
