"""``popbal mixture``: steady or transient volume fractions of a polydisperse mixture."""

from __future__ import annotations

import argparse
from pathlib import Path

from popbal.closures import DEFAULT_CORRELATION_TIME, DEFAULT_DRAG_RATE
from popbal.commands.common import add_field_arguments, folder_metadata, load_kinematics, number_list
from popbal.io.run_folder import run_folder
from popbal.mixture.exchange import DIFFUSION_OPTIONS
from popbal.mixture.outputs import write_mixture_outputs
from popbal.mixture.size_classes import SizeClasses, size_classes
from popbal.mixture.steady import steady_mixture
from popbal.mixture.transient import DEFAULT_TIME_STEP, evolve_mixture


def distribution_triple(text: str) -> tuple[float, float, int]:
    """Parse ``A,B,N``: two numbers and a number of classes."""
    values = number_list(text)
    if len(values) != 3 or values[2] != int(values[2]) or values[2] < 1:
        raise argparse.ArgumentTypeError(f"expected A,B,N with N a positive integer, got {text!r}")
    return values[0], values[1], int(values[2])


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "mixture",
        help="volume fractions of a polydisperse mixture: steady state by Newton, or after --t-end of flow",
    )
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--sizes", type=number_list, metavar="S[,S...]", help="explicit class sizes (with --fractions)")
    group.add_argument(
        "--lognormal",
        type=distribution_triple,
        metavar="MEDIAN,SIGMA,N",
        help="log-normal volume-fraction distribution (σ of ln s) cut into N classes",
    )
    group.add_argument(
        "--uniform",
        type=distribution_triple,
        metavar="LOW,HIGH,N",
        help="uniform distribution on [LOW, HIGH] cut into N classes",
    )
    parser.add_argument(
        "--fractions", type=number_list, metavar="F[,F...]", help="bed volume fractions of --sizes (sum 1)"
    )
    parser.add_argument(
        "--diffusion",
        choices=DIFFUSION_OPTIONS,
        default="class",
        help="class or common diffusivity (default %(default)s)",
    )
    parser.add_argument("--c", type=float, default=DEFAULT_DRAG_RATE, help="drag rate c, 1/s (default %(default)s)")
    parser.add_argument(
        "--tau", type=float, default=DEFAULT_CORRELATION_TIME, help="correlation time, s (default %(default)s)"
    )
    parser.add_argument(
        "--t-end", type=float, default=None, help="run this long (s) from a well-mixed bed instead of the steady state"
    )
    parser.add_argument(
        "--dt", type=float, default=DEFAULT_TIME_STEP, help="implicit step with --t-end, s (default %(default)s)"
    )
    add_field_arguments(parser)
    parser.add_argument(
        "--out", type=Path, default=Path("popbal-mixture"), help="output directory (default %(default)s)"
    )
    parser.set_defaults(run=run, task="mixture")


def classes_from_arguments(args: argparse.Namespace) -> SizeClasses:
    """The size classes chosen by ``--sizes/--fractions``, ``--lognormal`` or ``--uniform``."""
    if args.sizes is not None:
        if args.fractions is None:
            raise ValueError("--sizes needs --fractions")
        return size_classes(args.sizes, args.fractions)
    if args.fractions is not None:
        raise ValueError("--fractions applies only to --sizes")
    if args.lognormal is not None:
        median, sigma, n = args.lognormal
        return size_classes(lognormal=(median, sigma), n=n)
    low, high, n = args.uniform
    return size_classes(uniform=(low, high), n=n)


def run(args: argparse.Namespace) -> int:
    classes = classes_from_arguments(args)
    with run_folder(args.out) as folder:
        field = load_kinematics(args, n_classes=len(classes))
        configuration = {
            "command": "mixture",
            "classes": classes.description,
            "sizes": classes.sizes.tolist(),
            "fractions": classes.fractions.tolist(),
            "diffusion": args.diffusion,
            "c": args.c,
            "tau": args.tau,
            "t_end": args.t_end,
        }
        if args.t_end is None:
            result = steady_mixture(field, classes, c=args.c, tau=args.tau, diffusion=args.diffusion, progress=True)
            solver = {"residual": result.residual, "newton_iterations": result.iterations, **result.info}
            title = "steady state"
        else:
            result = evolve_mixture(
                field,
                classes,
                None,
                args.t_end,
                dt=args.dt,
                c=args.c,
                tau=args.tau,
                diffusion=args.diffusion,
                progress=True,
            )
            solver = {**result.info, **result.worst_over_time()}
            configuration["dt"] = args.dt
            title = f"after {args.t_end:g} s"
        metadata = folder_metadata(folder, configuration, field)
        summary = write_mixture_outputs(folder.path, result, solver, metadata, title=title)
    print(f"{len(classes)} classes ({classes.description}), {title}")
    for entry in summary["classes"]:
        size, fraction, error = entry["size"], entry["bed_fraction"], entry["inventory_error"]
        print(f"  s = {size:<8.4g} bed fraction {fraction:.4f}, inventory error {error:.1e}")
    x, z = summary["largest_mean_size_at"]
    print(
        f"mean size {summary['mean_size_range'][0]:.4g} … {summary['mean_size_range'][1]:.4g}, largest at (x, z) = "
        f"({x:.3f}, {z:.3f}) m; max |Σφ − 1| = {summary['sum_error']:.1e}, min φ = {summary['min_fraction']:.1e}"
    )
    print(f"wrote {args.out}/summary.json, {', '.join(summary['files'].values())}")
    return 0
