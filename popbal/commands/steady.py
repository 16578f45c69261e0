"""``popbal steady``: direct steady states of intruders of several sizes."""

from __future__ import annotations

import argparse
from pathlib import Path

from popbal.commands.common import (
    add_field_arguments,
    add_model_arguments,
    add_ratio_argument,
    folder_metadata,
    load_kinematics,
    model_configuration,
    model_from_arguments,
)
from popbal.io.run_folder import run_folder
from popbal.solvers.steady import DEFAULT_ACCURACY, RESOLUTIONS, steady_intruder


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("steady", help="steady intruder densities by a direct sparse solve")
    add_ratio_argument(parser)
    add_field_arguments(parser)
    add_model_arguments(parser)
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


def run(args: argparse.Namespace) -> int:
    with run_folder(args.out) as folder:
        field = load_kinematics(args)
        model = model_from_arguments(args)
        result = steady_intruder(field, args.ratio, model=model, accuracy=args.accuracy, resolution=args.resolution)
        configuration = {
            "command": "steady",
            "size_ratios": list(args.ratio),
            "accuracy": args.accuracy,
            "resolution": args.resolution,
            **model_configuration(model),
        }
        metadata = folder_metadata(folder, configuration, field)
        summary = result.write(folder.path, metadata, solution_grids=True)
    for entry in summary["sizes"]:
        error = entry["error_estimate"]
        print(
            f"s/s̄ = {entry['size_ratio']:<4g} centroid (x, z) = ({entry['centroid_x']:.4f}, {entry['centroid_z']:.4f}) m, "
            f"std ({1e3 * entry['std_x']:.2f}, {1e3 * entry['std_z']:.2f}) mm ± ({100 * error['relative_std_x']:.1f}, "
            f"{100 * error['relative_std_z']:.1f}) %, L1 error ≈ {error['l1']:.1e}, grid {entry['solution_grid'][0]}×"
            f"{entry['solution_grid'][1]}, {entry['solve_time_s']:.2f} s"
        )
    print(
        f"wrote {args.out}/summary.json, {summary['figure']} and {2 * len(summary['sizes'])} VTU files "
        "(each size on the field's grid and on its own solution grid)"
    )
    return 0
