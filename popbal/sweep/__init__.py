"""Sweeps of steady intruder densities over s/s̄ × c × τ (× fields) on dask.distributed.

Needs the ``sweep`` extra (dask[distributed], xarray, h5netcdf); importing this
package does not import them.
"""

from popbal.sweep.connection import DEFAULT_CONNECT_TIMEOUT, SchedulerUnreachable
from popbal.sweep.points import DamagedPointFile, field_fingerprint, solve_point
from popbal.sweep.sweep import SweepResult, run_sweep

__all__ = [
    "DEFAULT_CONNECT_TIMEOUT",
    "DamagedPointFile",
    "SchedulerUnreachable",
    "SweepResult",
    "field_fingerprint",
    "run_sweep",
    "solve_point",
]
