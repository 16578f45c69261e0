"""``popbal lagrangian``: intruder histograms from random-walking markers (the paper's method)."""

from __future__ import annotations

import argparse
from pathlib import Path

from popbal.closures import DEFAULT_DRAG_RATE
from popbal.commands.common import (
    add_field_arguments,
    add_ratio_argument,
    folder_metadata,
    load_kinematics,
)
from popbal.io.run_folder import run_folder
from popbal.lagrangian.markers import NOISE_SCHEMES, LagrangianIntruder, lagrangian_intruder


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("lagrangian", help="intruder histograms from random-walking markers after t_end")
    parser.add_argument("--markers", type=int, default=200_000, help="number of markers (default %(default)s)")
    parser.add_argument("--t-end", type=float, default=100.0, help="duration of flow, s (default %(default)s)")
    parser.add_argument(
        "--dt",
        type=float,
        default=None,
        help="time step, s (default: 0.01 for consistent, 2·tau for paper)",
    )
    parser.add_argument(
        "--noise-scheme",
        choices=NOISE_SCHEMES,
        default="paper",
        help="noise scheme: paper kicks (≙ ito, tau = dt/2) or consistent (≙ fick) (default %(default)s)",
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed ≥ 0 (default %(default)s)")
    add_ratio_argument(parser)
    add_field_arguments(parser)
    parser.add_argument("--c", type=float, default=DEFAULT_DRAG_RATE, help="drag rate c, 1/s (default %(default)s)")
    parser.add_argument(
        "--tau",
        type=float,
        default=None,
        help="correlation time, s (default 1e-3; for paper it sets dt = 2·tau)",
    )
    parser.add_argument("--out", type=Path, default=Path("popbal-lagrangian"), help="output directory (default %(default)s)")
    parser.set_defaults(run=run, task="lagrangian")


def run(args: argparse.Namespace) -> int:
    with run_folder(args.out) as folder:
        field = load_kinematics(args)
        runs = [
            lagrangian_intruder(
                field,
                ratio,
                n_markers=args.markers,
                t_end=args.t_end,
                dt=args.dt,
                noise_scheme=args.noise_scheme,
                seed=args.seed,
                c=args.c,
                tau=args.tau,
                progress=True,
            )
            for ratio in args.ratio
        ]
        configuration = {
            "command": "lagrangian",
            "noise_scheme": args.noise_scheme,
            "n_markers": args.markers,
            "t_end": args.t_end,
            "dt": runs[0].dt,
            "seed": args.seed,
            "c": args.c,
            "tau": runs[0].params.tau,
            "matched_closure": runs[0].params.closure,
            "size_ratios": list(args.ratio),
        }
        summary = LagrangianIntruder.write_runs(
            runs,
            folder.path,
            folder_metadata(folder, configuration, field),
            title=f"{args.noise_scheme} markers after {args.t_end:g} s",
        )
    for entry in summary["sizes"]:
        print(
            f"s/s̄ = {entry['size_ratio']:<4g} peak at (x, z) = ({entry['peak_x']:.3f}, {entry['peak_z']:.3f}) m, "
            f"{entry['mass_within_3cm']:.3f} within 3 cm, {entry['marker_steps_per_second']:.3g} marker-steps/s"
        )
    print(f"wrote {args.out}/summary.json, {summary['figure']} and {len(summary['sizes'])} VTU files")
    return 0
