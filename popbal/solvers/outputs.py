"""The files of intruder results: per-size summary entries, intruder velocities, solution grids.

:meth:`popbal.SegregationResult.write` of an :class:`~popbal.IntruderDensity` and of an
:class:`~popbal.IntruderEvolution` (and :meth:`popbal.IntruderEvolution.write_runs`) call
:func:`steady_files` and :func:`evolution_files`, which add what only a solver result knows (the
residuals, error estimates and solve times; the grid each steady size was solved on) to the
files of :func:`popbal.io.intruder_outputs.intruder_files`. The result classes are named for
the type checker only: they import this module.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from popbal.errors import InputTypeError
from popbal.io.intruder_outputs import intruder_files, size_label
from popbal.io.result_files import ResultFiles, VtuFile
from popbal.operator.transport import IntruderTransport

if TYPE_CHECKING:
    from popbal.solvers.results import IntruderDensity
    from popbal.solvers.transient import IntruderEvolution


def steady_records(result: IntruderDensity) -> list[dict[str, Any]]:
    """The per-size entries of a steady result's ``summary.json`` and VTU metadata.

    ``residual``, ``solve_time_s`` (s), ``solution_grid`` (cells), ``centroid_x``,
    ``centroid_z``, ``std_x``, ``std_z`` (m) on the size's own grid, and ``error_estimate`` if
    estimated.
    """
    records = []
    for k in range(result.sizes.size):
        moments = result.moments(k)
        record = {
            "residual": float(result.residual[k]),
            "solve_time_s": float(result.solve_time[k]),
            "solution_grid": list(result.grids[k].shape),
            "centroid_x": moments.centroid_x,
            "centroid_z": moments.centroid_z,
            "std_x": moments.std_x,
            "std_z": moments.std_z,
        }
        if k < len(result.estimates):
            record["error_estimate"] = result.estimates[k].as_dict()
        records.append(record)
    return records


def evolution_record(run: IntruderEvolution) -> dict[str, Any]:
    """The entry of a transient run's size.

    ``mass_error``, ``solve_time_s`` (s), ``n_steps`` and ``error_estimate`` (of the density at
    ``t_end``) if estimated.
    """
    record: dict[str, Any] = {
        "mass_error": run.mass_error,
        "solve_time_s": run.info["wall_time"],
        "n_steps": run.info["n_steps"],
    }
    if run.estimates:
        record["error_estimate"] = run.estimates[0].as_dict()
    return record


def steady_files(
    result: IntruderDensity,
    metadata: Mapping[str, Any],
    *,
    title: str | None = None,
    stem: str | None = None,
    extras: Sequence[Mapping[str, Any]] | None = None,
    solution_grids: bool = False,
) -> ResultFiles:
    """The files of a steady result: those of :func:`intruder_files`, and each size on its solution grid if asked.

    ``title`` is ``"steady state"`` and ``stem`` ``"steady"`` by default. ``solution_grids`` adds
    ``<stem>_<size>_solution_grid.vtu`` (``density`` in 1/m² and ``mask`` on the grid the size
    was solved on), whose metadata holds the size's summary entry.
    """
    title, stem = title or "steady state", stem or "steady"
    records = _with_extras(steady_records(result), extras)
    transport = IntruderTransport(result.field)
    files = intruder_files(
        result.field.grid,
        [float(size) for size in result.sizes],
        [result.select(k) for k in range(result.sizes.size)],
        [transport.cell_drift(float(size), result.model) for size in result.sizes],
        records,
        metadata,
        title=title,
        stem=stem,
    )
    if not solution_grids:
        return files
    native = [
        VtuFile(
            f"{stem}_{size_label(size)}_solution_grid.vtu",
            grid,
            {"density": density, "mask": grid.mask.astype(float)},
            {**metadata, **entry},
        )
        for size, grid, density, entry in zip(result.sizes, result.grids, result.native_densities, files.summary["sizes"])
    ]
    return replace(files, vtu=[*files.vtu, *native])


def evolution_files(
    runs: Sequence[IntruderEvolution],
    metadata: Mapping[str, Any],
    *,
    title: str | None = None,
    stem: str | None = None,
    extras: Sequence[Mapping[str, Any]] | None = None,
) -> ResultFiles:
    """The files of transient runs of one size each, written together on the first run's field.

    ``title`` is ``"after <t_end> s"`` of the first run and ``stem`` ``"evolve"`` by default.
    """
    title, stem = title or f"after {runs[0].times[-1]:g} s", stem or "evolve"
    field = runs[0].field
    transport = IntruderTransport(field)
    return intruder_files(
        field.grid,
        [run.size_ratio for run in runs],
        [run.density for run in runs],
        [transport.cell_drift(run.size_ratio, run.model) for run in runs],
        _with_extras([evolution_record(run) for run in runs], extras),
        metadata,
        title=title,
        stem=stem,
    )


def _with_extras(records: list[dict[str, Any]], extras: Sequence[Mapping[str, Any]] | None) -> list[dict[str, Any]]:
    if extras is None:
        return records
    if len(extras) != len(records):
        raise InputTypeError(f"extras needs one mapping per size ({len(records)}), got {len(extras)}")
    return [{**record, **extra} for record, extra in zip(records, extras)]
