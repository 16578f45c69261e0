"""``popbal steady``: direct steady states of intruders of several sizes."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from popbal.closures import DEFAULT_CORRELATION_TIME
from popbal.commands.common import (
    FIELD_TAU,
    add_field_arguments,
    add_model_arguments,
    add_ratio_argument,
    folder_metadata,
    load_kinematics,
    model_configuration,
    model_from_arguments,
)
from popbal.dem.measured_tau import METADATA_KEY, MeasuredTau, field_measured_taus, measured_tau_for
from popbal.errors import InputError
from popbal.fields.kinematic import KinematicField
from popbal.io.run_folder import RunFolder, run_folder
from popbal.numerics.solver_threads import solver_threads
from popbal.solvers.steady import DEFAULT_ACCURACY, RESOLUTIONS, steady_intruder


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("steady", help="steady intruder densities by a direct sparse solve")
    add_ratio_argument(parser)
    add_field_arguments(parser)
    add_model_arguments(parser, field_tau=True)
    parser.add_argument(
        "--accuracy",
        type=float,
        default=DEFAULT_ACCURACY,
        help="largest estimated relative error of the widths (default %(default)s)",
    )
    parser.add_argument(
        "--resolution",
        choices=RESOLUTIONS,
        default="auto",
        help="auto: a converged solution grid per size (default); field: the field's own grid",
    )
    parser.add_argument("--out", type=Path, default=Path("popbal-steady"), help="output directory (default %(default)s)")
    parser.set_defaults(run=run, task="steady")


def measured_taus(field: KinematicField, ratios: list[float]) -> list[MeasuredTau]:
    """The τ the field measured for each size of ``ratios`` (``--tau field``).

    Raises
    ------
    InputError
        If the field carries no measured τ, or none for one of the sizes.
    """
    measured = field_measured_taus(field.metadata)
    if not measured:
        raise InputError(
            f"--tau field: the field {field.metadata.get('file', '')!r} carries no measured τ (metadata {METADATA_KEY!r}); "
            "give --tau in s, or a DEM field built by validation/dem/build_grids.py"
        )
    missing = [ratio for ratio in ratios if measured_tau_for(field.metadata, ratio) is None]
    if missing:
        have = ", ".join(f"{m.size_ratio:g}" for m in measured)
        raise InputError(
            f"--tau field: the field measured τ for s/s̄ = {have} only, not for {', '.join(f'{r:g}' for r in missing)}; "
            "ask for measured sizes (--ratio) or give --tau in s"
        )
    return [measured_tau_for(field.metadata, ratio) for ratio in ratios]  # type: ignore[misc]


def tau_offer(field: KinematicField, ratios: list[float]) -> list[str]:
    """What to tell a user who gave no ``--tau`` on a field that measured τ: its τ for each size asked and how to use it."""
    measured = field_measured_taus(field.metadata)
    if not measured:
        return []
    lines = [
        f"this field measured τ from its tracks' velocity autocorrelation; this run uses the default τ = {DEFAULT_CORRELATION_TIME:g} s:"
    ]
    for ratio in ratios:
        entry = measured_tau_for(field.metadata, ratio)
        lines.append(f"  {entry.describe()}" if entry is not None else f"  s/s̄ = {ratio:g}: not measured")
    lines.append(f"  --tau {FIELD_TAU} takes the field's τ for each size (sizes it measured only); --tau VALUE sets one τ in s")
    return lines


def run(args: argparse.Namespace) -> int:
    with run_folder(args.out) as folder:
        field = load_kinematics(args)
        if args.tau == FIELD_TAU:
            return _run_with_field_tau(args, folder, field)
        if args.tau is None:
            for line in tau_offer(field, args.ratio):
                print(line)
        model = model_from_arguments(args)
        start = time.perf_counter()
        result = steady_intruder(field, args.ratio, model=model, accuracy=args.accuracy, resolution=args.resolution)
        wall = time.perf_counter() - start
        configuration = {
            "command": "steady",
            "size_ratios": list(args.ratio),
            "accuracy": args.accuracy,
            "resolution": args.resolution,
            **model_configuration(model),
        }
        metadata = folder_metadata(folder, configuration, field)
        summary = result.write(folder.path, metadata, solution_grids=True)
    _print_sizes(summary)
    if len(summary["sizes"]) > 1:
        sizes = len(summary["sizes"])
        print(f"{sizes} sizes solved in {wall:.2f} s, up to {solver_threads()} at a time (each size's time above is its own)")
    print(
        f"wrote {args.out}/summary.json, {summary['figure']} and {2 * len(summary['sizes'])} VTU files "
        "(each size on the field's grid and on its own solution grid)"
    )
    return 0


def _run_with_field_tau(args: argparse.Namespace, folder: RunFolder, field: KinematicField) -> int:
    """``--tau field``: each size with the τ the field measured for it, written to its own folder ``s<ratio>``."""
    for ratio, measured in zip(args.ratio, measured_taus(field, args.ratio), strict=True):
        print(f"{measured.describe()} (from the field's metadata: {measured.source})")
        model = model_from_arguments(args, tau=measured.tau)
        result = steady_intruder(field, ratio, model=model, accuracy=args.accuracy, resolution=args.resolution)
        configuration = {
            "command": "steady",
            "size_ratios": [ratio],
            "accuracy": args.accuracy,
            "resolution": args.resolution,
            "tau_from_field": measured.as_dict(),
            **model_configuration(model),
        }
        summary = result.write(folder.path / f"s{ratio:g}", folder_metadata(folder, configuration, field), solution_grids=True)
        _print_sizes(summary)
    print(f"wrote {args.out}/s<ratio>/ for each of {len(args.ratio)} sizes (each with its own τ: summary.json, figure, VTU files)")
    return 0


def _print_sizes(summary: dict) -> None:
    for entry in summary["sizes"]:
        error = entry["error_estimate"]
        print(
            f"s/s̄ = {entry['size_ratio']:<4g} centroid (x, z) = ({entry['centroid_x']:.4f}, {entry['centroid_z']:.4f}) m, "
            f"std ({1e3 * entry['std_x']:.2f}, {1e3 * entry['std_z']:.2f}) mm ± ({100 * error['relative_std_x']:.1f}, "
            f"{100 * error['relative_std_z']:.1f}) %, L1 error ≈ {error['l1']:.1e}, grid {entry['solution_grid'][0]}×"
            f"{entry['solution_grid'][1]}, {entry['solve_time_s']:.2f} s"
        )
