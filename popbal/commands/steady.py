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
)
from popbal.io.intruder_outputs import write_intruder_outputs
from popbal.io.run_folder import run_folder
from popbal.operator.transport import IntruderTransport
from popbal.solvers.steady import steady_intruder


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("steady", help="steady intruder densities by a direct sparse solve")
    add_ratio_argument(parser)
    add_field_arguments(parser)
    add_model_arguments(parser)
    parser.add_argument("--out", type=Path, default=Path("popbal-steady"), help="output directory (default %(default)s)")
    parser.set_defaults(run=run, task="steady")


def run(args: argparse.Namespace) -> int:
    with run_folder(args.out) as folder:
        field = load_kinematics(args)
        result = steady_intruder(field, args.ratio, c=args.c, tau=args.tau, closure=args.closure)
        transport = IntruderTransport(field)
        configuration = {"command": "steady", "size_ratios": list(args.ratio), **model_configuration(args)}
        summary = write_intruder_outputs(
            folder.path,
            field,
            result.size_ratios,
            [result.select(k) for k in range(result.size_ratios.size)],
            [transport.cell_drift(r, result.params) for r in result.size_ratios],
            [{"residual": float(res), "solve_time_s": float(t)} for res, t in zip(result.residual, result.solve_time)],
            folder_metadata(folder, configuration, field),
            title="steady state",
            stem="steady",
        )
    for entry in summary["sizes"]:
        print(
            f"s/s̄ = {entry['size_ratio']:<4g} peak at (x, z) = ({entry['peak_x']:.3f}, {entry['peak_z']:.3f}) m, "
            f"{entry['mass_within_3cm']:.3f} within 3 cm, residual {entry['residual']:.1e}, {entry['solve_time_s']:.3f} s"
        )
    print(f"wrote {args.out}/summary.json, {summary['figure']} and {len(summary['sizes'])} VTU files")
    return 0
