"""Screen many candidate designs: a sweep over xacro args or model files, run on Dask.

``read_sweep`` checks a sweep file (``docs/sweeps.md``); ``run_sweep`` computes every candidate
that has no record in the output folder yet (resumable, on an embedded local cluster or an
existing Dask scheduler); ``write_table`` and ``write_report`` turn the records into
``results.parquet`` and ``report.html``. ``sweep`` does all three::

    from handpinch.sweep import sweep
    outcome = sweep("examples/sweep_link_ratios.yaml", "link_ratios")
"""

from __future__ import annotations

from pathlib import Path

from .engine import Outcome, plan, run_sweep
from .spec import SweepSpec, read_sweep
from .table import frame, write_table

__all__ = ["Outcome", "SweepSpec", "frame", "plan", "read_sweep", "run_sweep", "sweep", "write_table"]


def sweep(path: str | Path, out: str | Path, *, scheduler: str | None = None, workers: int | None = None,
          report: bool = True) -> Outcome:
    """Read a sweep file, compute what is missing in ``out``, write the table and the report.

    Returns
    -------
    Outcome
        What was reused, computed, failed and lost; the files are in ``out``.
    """
    spec = read_sweep(path)
    outcome = run_sweep(spec, out, scheduler=scheduler, workers=workers)
    planned = plan(spec)
    write_table(spec, planned, Path(out))
    if report:
        from .report import write_report

        write_report(spec, planned, Path(out))
    return outcome
