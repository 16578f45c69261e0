"""``popbal run config.toml [--dry-run]``: a whole run described by a TOML run file."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from popbal.fields.kinematic import KinematicField
from popbal.figure2 import write_figure2
from popbal.io.intruder_outputs import size_label
from popbal.io.metadata import run_metadata
from popbal.io.run_folder import run_folder
from popbal.io.runfile import RunFile, build_field, load_run_file
from popbal.io.state_storage import write_states
from popbal.io.vtk import write_grid_vtu
from popbal.io.xdmf import write_time_series
from popbal.memory import require_grid_memory
from popbal.mixture import steady_mixture
from popbal.solvers.steady import steady_intruder
from popbal.solvers.transient import IntruderEvolution, evolve_intruder


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("run", help="a whole run described by a TOML run file")
    parser.add_argument("config", type=Path, metavar="CONFIG.toml", help="run file (see popbal.io.runfile)")
    parser.add_argument("--dry-run", action="store_true", help="validate the run file and print the plan, without solving")
    parser.set_defaults(run=run)


def plan(run_file: RunFile) -> str:
    """What a run would do, one line per step (the ``--dry-run`` output)."""
    f, out = run_file.field, run_file.output
    source = f.source if f.path is None else f"{f.source} {run_file.resolve(f.path)}"
    if f.source == "piv":
        source += f" ({f.format}, min_samples = {f.min_samples})"
    lines = [f"run file   {run_file.path}: valid", f"field      {source}"]
    if run_file.grid.shape is not None:
        lines.append(f"grid       {run_file.grid.shape[0]} × {run_file.grid.shape[1]} cells")
    m = run_file.model
    lines.append(f"model      c = {m.c:g} 1/s, tau = {m.tau:g} s, closure {m.closure}, scaling exponent {m.scaling_exponent:g}")
    if run_file.intruder is not None:
        i = run_file.intruder
        timing = f", t_end = {i.t_end:g} s, dt = {i.dt:g} s" if i.solver == "evolve" else ""
        lines.append(f"intruder   {i.solver} s/s̄ = {', '.join(f'{r:g}' for r in i.size_ratios)}{timing}")
    else:
        mix = run_file.mixture
        lines.append(f"mixture    sizes {mix.sizes}, fractions {mix.fractions}")
    extras = [name for name in ("xdmf", "states", "render", "figure2") if getattr(out, name)]
    lines.append(f"outputs    {run_file.output_directory} (VTU, figure, summary.json; {', '.join(extras) or 'no extras'})")
    return "\n".join(lines)


def _intruders(run_file: RunFile, field: KinematicField, metadata: dict[str, Any], out: Path) -> dict[str, Any]:
    """Solve every intruder size and write the per-size outputs; returns the summary."""
    i, model = run_file.intruder, run_file.model.build()
    if i.solver == "steady":
        result = steady_intruder(field, i.size_ratios, model=model)
        return result.write(out, metadata, stem=i.solver)
    runs = [
        evolve_intruder(
            field,
            ratio,
            i.t_end,
            dt=i.dt,
            model=model,
            n_snapshots=i.n_snapshots,
            progress=True,
        )
        for ratio in i.size_ratios
    ]
    extras: list[dict[str, Any]] = [{} for _ in runs]
    for evolution, extra in zip(runs, extras):
        stem = f"evolve_{size_label(evolution.size_ratio)}"
        if run_file.output.xdmf:
            mask = np.broadcast_to(field.mask.astype(float), evolution.densities.shape)
            series = {"density": evolution.densities, "mask": mask}
            path = write_time_series(out / f"{stem}.xdmf", field.grid, evolution.times, series, metadata=metadata)
            extra["xdmf"] = path.name
        if run_file.output.states:
            path = write_states(out / f"{stem}_states.h5", field, evolution.times, evolution.densities, metadata=metadata)
            extra["states"] = path.name
    return IntruderEvolution.write_runs(runs, out, metadata, title=f"after {i.t_end:g} s", stem=i.solver, extras=extras)


def _mixture(run_file: RunFile, field: KinematicField, metadata: dict[str, Any], out: Path) -> dict[str, Any]:
    """Solve the steady mixture and write its VTU file, figures and ``summary.json``."""
    mix = run_file.mixture
    result = steady_mixture(field, mix.sizes, mix.fractions, model=run_file.model.build(mix.diffusion), progress=True)
    return result.write(out, metadata)


def execute(run_file: RunFile) -> dict[str, Any]:
    """Build the field, solve, and write every output the run file asks for; returns the summary.

    The outputs appear in the run file's output folder only once all are written
    (see :func:`popbal.io.run_folder.run_folder`).
    """
    with run_folder(run_file.output_directory) as folder:
        field, report = build_field(run_file, progress=True)
        task = "mixture" if run_file.intruder is None else run_file.intruder.solver
        n_classes = 1 if run_file.mixture is None else len(run_file.mixture.sizes)
        require_grid_memory(field.shape, task, n_classes=n_classes)
        out = folder.path
        configuration = {"command": "run", "run_file": str(run_file.path), **run_file.configuration}
        metadata = {**run_metadata(configuration, field.metadata), "run_id": folder.run_id}
        if report is not None:
            write_grid_vtu(out / "piv_ensemble.vtu", field.grid, report.cell_data(), metadata=metadata)
        if run_file.output.figure2:
            write_figure2(field, out, metadata=metadata)
        solve = _intruders if run_file.intruder is not None else _mixture
        summary = solve(run_file, field, metadata, out)
        if run_file.output.render:
            from popbal.render import render_file

            vtk_files = [entry["vtk"] for entry in summary.get("sizes", [])] or [summary["files"]["vtk"]]
            for name in vtk_files:
                render_file(out / name, (out / name).with_suffix(".png"))
    return summary


def run(args: argparse.Namespace) -> int:
    run_file = load_run_file(args.config)
    if args.dry_run:
        print(plan(run_file))
        return 0
    summary = execute(run_file)
    for entry in summary.get("sizes", []):
        print(f"s/s̄ = {entry['size_ratio']:<4g} peak at (x, z) = ({entry['peak_x']:.3f}, {entry['peak_z']:.3f}) m")
    print(f"wrote {run_file.output_directory}")
    return 0
