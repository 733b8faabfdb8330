"""Studies at scale: ``nsppc sweep SPEC --out DIR`` runs many experiments of one base config on Dask.

* :mod:`~nsppc.sweep.spec`: the sweep file (``docs/sweep.md``) and its structural checks;
* :mod:`~nsppc.sweep.keypath`: key paths (``controller.k1``) written into a config mapping;
* :mod:`~nsppc.sweep.expand`: the experiments, each parsed by the config package before anything runs, and ids;
* :mod:`~nsppc.sweep.task`: one experiment on a worker, a row out (a failed run is a row too);
* :mod:`~nsppc.sweep.engine`: the Dask cluster (local or existing), submission with retries, collection;
* :mod:`~nsppc.sweep.table`: ``results.parquet``, rewritten atomically as rows finish;
* :mod:`~nsppc.sweep.progress`: the progress line;
* :mod:`~nsppc.sweep.report` and :mod:`~nsppc.sweep.pareto`: ``report.md`` and its figures;
* :mod:`~nsppc.sweep.runner`: :func:`run_sweep`, the command's order of work.
"""

from nsppc.sweep.expand import Experiment, expand
from nsppc.sweep.runner import SweepResult, prepare, run_sweep
from nsppc.sweep.spec import SweepSpec, SweepSpecError, load_spec

__all__ = ["Experiment", "SweepResult", "SweepSpec", "SweepSpecError", "expand", "load_spec", "prepare", "run_sweep"]
