"""Parameter sweeps over seeds: the sweep file, the Dask runner, the results ledger, the command.

- :mod:`~plaiting.sweep.plan`: a sweep file validated into a plan of runs (names, overrides,
  scenario digests);
- :mod:`~plaiting.sweep.runner`: runs the plan on Dask, one run file per run, skipping what the
  ledger holds; :mod:`~plaiting.sweep.task`: one run inside its worker (run or resume,
  analyse, enter);
- :mod:`~plaiting.sweep.summary`: the summary table (CSV, Parquet);
- :mod:`~plaiting.sweep.ledger`: the results ledger, one JSON entry per finished run, and how a
  plan's runs stand against it; :mod:`~plaiting.sweep.entry`: what an entry holds;
  :mod:`~plaiting.sweep.fingerprint`: the trajectory fingerprint of the code;
- :mod:`~plaiting.sweep.cli`: the ``jbox sweep`` command.
"""
