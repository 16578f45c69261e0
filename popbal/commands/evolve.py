"""``popbal evolve``: intruder densities after a finite time of flow, by implicit stepping."""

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
from popbal.operator.schemes import SOLUTION_SCHEMES
from popbal.solvers.transient import DEFAULT_TIME_STEP, IntruderEvolution, evolve_intruder


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("evolve", help="intruder densities after t_end of flow from a uniform start")
    parser.add_argument("--t-end", type=float, default=100.0, help="duration of flow, s (default %(default)s)")
    parser.add_argument("--dt", type=float, default=DEFAULT_TIME_STEP, help="implicit step, s (default %(default)s)")
    add_ratio_argument(parser)
    add_field_arguments(parser)
    add_model_arguments(parser)
    parser.add_argument(
        "--scheme",
        choices=tuple(SOLUTION_SCHEMES),
        default="corrected",
        help="face scheme: corrected (second order, non-negative; default) or exponential_fitting (first order, faster)",
    )
    parser.add_argument("--refinement", type=int, default=1, help="solution cells per field cell along each axis (default %(default)s)")
    parser.add_argument("--out", type=Path, default=Path("popbal-evolve"), help="output directory (default %(default)s)")
    parser.set_defaults(run=run, task="evolve")


def run(args: argparse.Namespace) -> int:
    with run_folder(args.out) as folder:
        field = load_kinematics(args)
        model = model_from_arguments(args)
        runs = [
            evolve_intruder(
                field,
                ratio,
                args.t_end,
                dt=args.dt,
                model=model,
                scheme=args.scheme,
                refinement=args.refinement,
                progress=True,
            )
            for ratio in args.ratio
        ]
        # the step actually used: t_end split into whole steps no longer than --dt
        configuration = {
            "command": "evolve",
            "t_end": args.t_end,
            "dt": runs[0].info["dt"],
            "dt_requested": args.dt,
            "size_ratios": list(args.ratio),
            "scheme": args.scheme,
            "refinement": args.refinement,
        }
        summary = IntruderEvolution.write_runs(
            runs,
            folder.path,
            folder_metadata(folder, {**configuration, **model_configuration(model)}, field),
            title=f"after {args.t_end:g} s",
            stem="evolve",
        )
    for entry, run in zip(summary["sizes"], runs, strict=True):
        e = run.error_estimate
        print(
            f"s/s̄ = {entry['size_ratio']:<4g} peak at (x, z) = ({entry['peak_x']:.3f}, {entry['peak_z']:.3f}) m, "
            f"{entry['mass_within_3cm']:.3f} within 3 cm, mass error {entry['mass_error']:.1e}; estimated spatial "
            f"error L1 {e.l1:.1e}, widths x {100 * e.relative_std_x:.1f} %, z {100 * e.relative_std_z:.1f} %"
        )
    print(f"wrote {args.out}/summary.json, {summary['figure']} and {len(summary['sizes'])} VTU files")
    return 0
