"""The files of marker runs: their histograms written as intruder densities.

:meth:`popbal.LagrangianIntruder.write` and :meth:`~popbal.LagrangianIntruder.write_runs` call
:func:`marker_files`: each run's histogram on its field's grid (1/m²) with the intruder velocity
of its model, through :func:`popbal.io.intruder_outputs.intruder_files`, so marker runs and
Eulerian results write the same files. The result class is named for the type checker only: it
imports this module.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from popbal.io.intruder_outputs import intruder_files
from popbal.io.result_files import ResultFiles
from popbal.operator.transport import IntruderTransport

if TYPE_CHECKING:
    from popbal.lagrangian.markers import LagrangianIntruder


def marker_record(run: LagrangianIntruder) -> dict[str, Any]:
    """The entry of a run's size: ``n_markers``, ``n_steps``, ``solve_time_s`` (s), ``marker_steps_per_second``."""
    return {
        "n_markers": run.n_markers,
        "n_steps": run.info["n_steps"],
        "solve_time_s": run.info["wall_time"],
        "marker_steps_per_second": run.info["marker_steps_per_second"],
    }


def marker_files(
    runs: Sequence[LagrangianIntruder], metadata: Mapping[str, Any], *, title: str | None = None, stem: str | None = None
) -> ResultFiles:
    """The files of marker runs of one size each, on the first run's field.

    ``title`` is ``"<noise scheme> markers after <t_end> s"`` of the first run and ``stem``
    ``"lagrangian"`` by default.
    """
    first = runs[0]
    title, stem = title or f"{first.noise_scheme} markers after {first.times[-1]:g} s", stem or "lagrangian"
    transport = IntruderTransport(first.field)
    return intruder_files(
        first.field.grid,
        [run.size_ratio for run in runs],
        [run.histogram() for run in runs],
        [transport.cell_drift(run.size_ratio, run.params) for run in runs],
        [marker_record(run) for run in runs],
        metadata,
        title=title,
        stem=stem,
    )
