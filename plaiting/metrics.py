"""The metrics of a run file: the one entry point for ``jbox analyse``, the reports, the sweeps,
the bench and ``plaiting.analyse``.

A run's metrics are the run-level ones (``mass_balance``, ``stability``, ``run``), the process
analysers (:mod:`plaiting.analysis.process`) and ``model1d``: the 1D model's prediction for the
run's own scenario beside what the DEM measured (:mod:`plaiting.model1d.beside`). The first two
come from :func:`plaiting.analysis.run_metrics.all_metrics`; the analysis floor may not import
the 1D model, so the two are put together here, one floor up, and every caller asks this
module. Which analysers a caller names decides what is computed; :data:`KNOWN` lists the
names.
"""

from __future__ import annotations

import os

import h5py

from plaiting.analysis.process import ANALYSERS, OPTIONAL_ANALYSERS
from plaiting.analysis.run_metrics import ALWAYS, all_metrics
from plaiting.errors import InputError, nearest
from plaiting.scenario_stored import stored_text

MODEL1D = "model1d"
KNOWN = (*ALWAYS, *ANALYSERS, *OPTIONAL_ANALYSERS, MODEL1D)  # every name that can be asked for
MODEL1D_READS = {"density_profile", "bed_tilt", "residence"}  # what the 1D comparison uses


def check_names(names, where: str = "--only") -> None:
    """Refuse an analyser name that is not in :data:`KNOWN` (one-line InputError)."""
    for name in names or []:
        if name not in KNOWN:
            raise InputError(f"unknown analyser '{name}'", where, nearest(name, list(KNOWN)))


def metrics_of(f: h5py.File, analyses=None) -> dict:
    """The metrics of an open run file: ``mass_balance``, ``stability``, ``run``, the process
    analysers named in ``analyses`` (None: all but the optional ones, which run only when
    named) and, when ``analyses`` is None or names it, ``model1d`` (with the analysers it
    reads)."""
    want_1d = analyses is None or MODEL1D in analyses
    process = None if analyses is None else set(analyses) & {*ANALYSERS, *OPTIONAL_ANALYSERS}
    if want_1d and process is not None:
        process |= MODEL1D_READS
    out = all_metrics(f, process)
    if want_1d and "density_profile" in out:
        from plaiting.model1d.beside import beside_dem

        out[MODEL1D] = beside_dem(stored_text(f.attrs), out)
    return out


def analyse_run(path: str | os.PathLike, analyses=None, *, trim: bool = False,
                where: str = "--only") -> dict:
    """The metrics of the run file at ``path`` (see :func:`metrics_of`); a damaged or foreign
    file is a :class:`dem.io.reader.RunFileError` (exit 2), an unknown name an InputError
    naming ``where``.

    ``trim``: keep only the named analyses and ``run`` (what ``jbox analyse --only`` prints);
    without it ``mass_balance``, ``stability`` and ``run`` are always there (what the sweeps
    and reports read).
    """
    from dem.io.reader import open_run

    check_names(analyses, where)
    with open_run(os.fspath(path)) as f:
        out = metrics_of(f, analyses)
    if trim and analyses:
        keep = set(analyses) | {"run"}
        out = {k: v for k, v in out.items() if k in keep}
    return out


__all__ = ["KNOWN", "MODEL1D", "analyse_run", "check_names", "metrics_of"]
