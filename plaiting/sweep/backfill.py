"""Backfill: add a series that later versions record to ledger entries made before them,
or analyse them again with analysers added or extended since, from their own run files.

    python -m plaiting.sweep.backfill LEDGER RUNS_DIR [--analyses NAME ... [--again]]
        [--dry-run]

A ledger entry keeps what its run gave when it was entered; an analysis added since (the
bed's budget, ``series.bed_budget``, :mod:`plaiting.analysis.bed_budget`) is missing from
the entries made before it. Where the run file is still on disk, the series can be computed
from it exactly as a new entry would compute it. This command does that, and only that:

- an entry is touched only when it lacks the series and ``RUNS_DIR/<its run_file>`` is a
  complete run file of the same run: the same scenario digest, seed and start-state digest
  as the entry (:func:`plaiting.sweep.entry.run_identity`). Anything else is listed with
  why it was left;
- the entry is rewritten atomically with the series added and
  ``provenance.backfilled`` saying what was added, by which jbox and commit, and when;
  nothing else in it changes (its digest, fingerprint and the sweep's verdict on it stay).

With ``--analyses NAME ...`` the named analysers (``jbox analyse --only`` names) are run
again on each entry's run file by this version, under the same identity check, and their
results replace the entry's (``metrics.<name>``, and the per-frame series an entry keeps
apart); names the sweep did not ask for are added to ``analyses``, and
``provenance.reanalysed`` gains a pass saying which, by which jbox and commit, and when
(the passes are kept, oldest first). An entry whose passes already name every analyser
"has it", unless ``--again`` (an analyser changed since its pass). Name the scrumple
analyser with the layer order: the layer order takes the run's fold length from the
scrumple result of the same pass. (The layer order of a fork, for one, gained its figures
over the tow laid after the fork, ``own_tow``; the scrumple analyser gives each fork's own
fold length.)

Exit 0 when every entry was handled (filled or already had it), 1 when some were left, 2 on
bad input.
"""

from __future__ import annotations

import sys
from datetime import UTC, datetime
from pathlib import Path

from plaiting.cli_help import Parser

SERIES = "bed_budget"


def _same_run(entry: dict, ident: dict | None) -> str:
    """'' when the run file's identity is the entry's, else why not."""
    from plaiting.sweep.ledger import identity_of

    if ident is None:
        return "its run file is not here"
    from plaiting.sweep.entry import done_run

    if not done_run(ident):
        return f"its run file is {ident['status'] or 'not complete'}"
    if identity_of(ident["scenario_sha256"], ident["seed"], ident["start_state_sha256"]) != \
            identity_of(entry.get("scenario_sha256"), entry.get("seed"),
                        entry.get("start_state_sha256", "")):
        return "its run file holds another run (scenario, seed or start state)"
    return ""


def backfill(ledger: Path, runs_dir: Path, dry_run: bool = False,
             analyses: list[str] | None = None, again: bool = False) -> list[tuple[str, str]]:
    """(entry name, what was done or why not) for every entry of ``ledger``: the budget
    series added, or with ``analyses`` those analysers run again (module docstring);
    ``again``: also where an earlier pass ran them (an analyser changed since)."""
    from plaiting.provenance import git_commit, jbox_version
    from plaiting.sweep.entry import run_identity
    from plaiting.sweep.ledger import read_ledger, write_entry

    _, entries, bad = read_ledger(ledger)
    out = [(name, f"left: {why}") for name, why in bad.items()]
    # the code as it stands before this pass writes anything (its entries dirty the tree)
    code = {"jbox": jbox_version(), "git_commit": git_commit() or ""}
    for name, e in sorted(entries.items()):
        if not (again and analyses) and _has_it(e, analyses):
            out.append((name, "has it"))
            continue
        run = runs_dir / str(e.get("run_file") or f"{name}.h5")
        why = _same_run(e, run_identity(run))
        if why:
            out.append((name, f"left: {why}"))
            continue
        if dry_run:
            out.append((name, "would fill"))
            continue
        stamp = {"from": run.name, **code,
                 "utc": datetime.now(UTC).isoformat(timespec="seconds")}
        if analyses:
            _reanalyse(e, run, analyses)
            prov = e.setdefault("provenance", {})
            prov["reanalysed"] = [*_passes(prov), {"analyses": list(analyses), **stamp}]
        else:
            _add_budget(e, run)
            e.setdefault("provenance", {})["backfilled"] = {"series": [SERIES], **stamp}
        write_entry(ledger, e)
        out.append((name, "filled"))
    return out


def _has_it(entry: dict, analyses: list[str] | None) -> bool:
    if not analyses:
        return SERIES in (entry.get("series") or {})
    done = {n for p in _passes(entry.get("provenance") or {}) for n in p.get("analyses", [])}
    return set(analyses) <= done


def _passes(prov: dict) -> list[dict]:
    """The entry's re-analysis passes, oldest first."""
    return list(prov.get("reanalysed") or [])


def _add_budget(entry: dict, run: Path) -> None:
    import h5py

    from plaiting.analysis.bed_budget import as_lists, run_file_series

    with h5py.File(run, "r") as f:
        entry["series"][SERIES] = as_lists(run_file_series(f))


def _reanalyse(entry: dict, run: Path, analyses: list[str]) -> None:
    """Replace ``entry``'s results of ``analyses`` by this version's, from ``run``."""
    from plaiting.metrics import analyse_run
    from plaiting.sweep.entry import split_series

    kept, series = split_series(analyse_run(run, analyses))
    metrics = entry.setdefault("metrics", {})
    for name in analyses:
        metrics[name] = kept.get(name)
        if name in series:
            entry.setdefault("series", {})[name] = series[name]
    entry["analyses"] = list(entry.get("analyses") or []) + [
        n for n in analyses if n not in (entry.get("analyses") or [])]


def main(argv=None) -> int:
    ap = Parser(prog="python -m plaiting.sweep.backfill",
                description=__doc__.split("\n\n")[0])
    ap.add_argument("ledger", help="a sweep's results ledger (results/<sweep>/)")
    ap.add_argument("runs", help="the sweep folder that holds the entries' run files")
    ap.add_argument("--analyses", nargs="+", metavar="NAME",
                    help="run these analysers again and replace their results")
    ap.add_argument("--again", action="store_true",
                    help="with --analyses: also entries an earlier pass analysed (an "
                         "analyser changed since)")
    ap.add_argument("--dry-run", action="store_true", help="say what would be done")
    a = ap.parse_args(argv)
    for path, what in ((a.ledger, "ledger"), (a.runs, "runs")):
        if not Path(path).is_dir():
            print(f"error: {what}: {path} is not a folder; give the sweep's "
                  f"{'results ledger' if what == 'ledger' else 'folder of run files'}",
                  file=sys.stderr)
            return 2
    if a.analyses:
        from plaiting.errors import InputError
        from plaiting.metrics import check_names

        try:
            check_names(a.analyses, "--analyses")
        except InputError as exc:
            print(exc.line(), file=sys.stderr)
            return 2
    done = backfill(Path(a.ledger), Path(a.runs), a.dry_run, a.analyses, a.again)
    for name, what in done:
        print(f"  {what}: {name}")
    left = sum(w.startswith("left") for _, w in done)
    print(f"{len(done)} entries: {sum(w == 'filled' for _, w in done)} filled, "
          f"{sum(w == 'has it' for _, w in done)} had it, {left} left")
    return 1 if left else 0


if __name__ == "__main__":
    sys.exit(main())
