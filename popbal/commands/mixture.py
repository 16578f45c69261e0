"""``popbal mixture``: steady or transient volume fractions of a polydisperse mixture.

Steady runs print one line per Newton step (step, residual, next pseudo-time
step, elapsed time). Steady and transient runs refine the field's grid until every class map of
the steady state meets ``--accuracy`` (``--resolution auto``, the default).
Runs on the field's own grid (``--resolution field``) store their
last state in the output folder after every Newton step or snapshot
(``.popbal-mixture-checkpoint.npz``, written atomically, removed when the run
finishes); ``--restart`` continues an interrupted run from it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from popbal.closures import diffusivity_law
from popbal.commands.common import (
    add_field_arguments,
    add_model_arguments,
    folder_metadata,
    load_kinematics,
    model_configuration,
    model_from_arguments,
    number_list,
)
from popbal.errors import InputError
from popbal.io.run_folder import run_folder
from popbal.mixture.exchange import DIFFUSION_OPTIONS
from popbal.mixture.newton import NewtonProgress
from popbal.mixture.size_classes import SizeClasses, size_classes
from popbal.mixture.steady import RESOLUTIONS, steady_mixture
from popbal.mixture.transient import DEFAULT_TIME_STEP, evolve_mixture
from popbal.numerics.grid_design import DEFAULT_ACCURACY
from popbal.operator.schemes import SOLUTION_SCHEMES

#: Name of the checkpoint file in the output folder.
CHECKPOINT_NAME = ".popbal-mixture-checkpoint.npz"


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
    group.add_argument(
        "--sieve",
        type=Path,
        metavar="FILE",
        help="measured sieve curve: a CSV file of size,passing-fraction rows (passing from 0 to 1), cut into "
        "--classes classes of equal volume",
    )
    parser.add_argument("--classes", type=int, metavar="N", help="number of classes of --sieve")
    parser.add_argument("--fractions", type=number_list, metavar="F[,F...]", help="bed volume fractions of --sizes (sum 1)")
    parser.add_argument(
        "--diffusion",
        choices=DIFFUSION_OPTIONS,
        default="class",
        help="class or common diffusivity (default %(default)s)",
    )
    add_model_arguments(parser)
    parser.add_argument(
        "--scaling-exponent",
        type=float,
        default=None,
        metavar="ALPHA",
        help="kinetic-stress scaling f = (s̄_H/s)^ALPHA (default: the paper's f = s̄_H/s)",
    )
    parser.add_argument("--t-end", type=float, default=None, help="run this long (s) from a well-mixed bed instead of the steady state")
    parser.add_argument("--dt", type=float, default=DEFAULT_TIME_STEP, help="implicit step with --t-end, s (default %(default)s)")
    parser.add_argument(
        "--scheme", choices=tuple(SOLUTION_SCHEMES), default="corrected",
        help="face scheme: corrected (second order, non-negative; default) or exponential_fitting (first order, faster)",
    )  # fmt: skip
    parser.add_argument(
        "--no-error-estimate", dest="estimate_error", action="store_false",
        help="skip the steady state's error estimate (a second solve on the grid twice as coarse)",
    )  # fmt: skip
    parser.add_argument(
        "--resolution", choices=RESOLUTIONS, default="auto",
        help="auto: the field's grid, refined until every class map of the steady state meets --accuracy (default); "
        "field: the field's own grid, restartable (--restart)",
    )  # fmt: skip
    parser.add_argument(
        "--accuracy", type=float, default=DEFAULT_ACCURACY,
        help="largest estimated relative error of every class map's widths and of the mean-size map with --resolution auto "
        "(default %(default)s)",
    )  # fmt: skip
    add_field_arguments(parser)
    parser.add_argument("--out", type=Path, default=Path("popbal-mixture"), help="output directory (default %(default)s)")
    parser.add_argument(
        "--restart",
        action="store_true",
        help=f"continue an interrupted run from the last state stored in --out ({CHECKPOINT_NAME})",
    )
    parser.set_defaults(run=run, task="mixture")


def classes_from_arguments(args: argparse.Namespace) -> SizeClasses:
    """The size classes chosen by ``--sizes/--fractions``, ``--lognormal`` or ``--uniform``."""
    if args.sizes is not None:
        if args.fractions is None:
            raise InputError("--sizes needs --fractions")
        return size_classes(args.sizes, args.fractions)
    if args.fractions is not None:
        raise InputError("--fractions applies only to --sizes")
    if (args.classes is not None) != (args.sieve is not None):
        raise InputError("--sieve and --classes go together")
    if args.sieve is not None:
        return size_classes(sieve=read_sieve_curve(args.sieve), n=args.classes)
    if args.lognormal is not None:
        median, sigma, n = args.lognormal
        return size_classes(lognormal=(median, sigma), n=n)
    low, high, n = args.uniform
    return size_classes(uniform=(low, high), n=n)


def read_sieve_curve(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Sizes and passing fractions from a CSV file of ``size,passing`` rows (``#`` comments and a header allowed)."""
    rows = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        fields = [item.strip() for item in text.split(",")]
        try:
            values = [float(item) for item in fields]
        except ValueError:
            if rows:
                raise InputError(f"{path}, line {number}: expected two numbers size,passing, got {text!r}") from None
            continue  # a header
        if len(values) != 2:
            raise InputError(f"{path}, line {number}: expected two numbers size,passing, got {text!r}")
        rows.append(values)
    if len(rows) < 2:
        raise InputError(f"{path} holds {len(rows)} rows of size,passing; a sieve curve needs at least two")
    curve = np.array(rows)
    return curve[:, 0], curve[:, 1]


def print_newton_step(progress: NewtonProgress) -> None:
    """One line per accepted Newton step, on standard error."""
    dt = "∞" if not np.isfinite(progress.dt) else f"{progress.dt:.3g} s"
    print(
        f"Newton step {progress.step}: residual {progress.residual:.2e}, next Δt {dt}, "
        f"{progress.krylov} GMRES iterations, {progress.wall_time:.1f} s",
        file=sys.stderr,
        flush=True,
    )


def run(args: argparse.Namespace) -> int:
    classes = classes_from_arguments(args)
    if args.diffusion == "common" and args.diffusivity_exponent is not None:
        raise InputError("give either --diffusion common or --diffusivity-exponent, not both")
    exponent = 0.0 if args.diffusion == "common" else args.diffusivity_exponent
    model = model_from_arguments(args, diffusivity=diffusivity_law(args.diffusivity, exponent, args.diffusivity_coefficient))
    adapted = args.resolution == "auto"
    if adapted and args.restart:
        raise InputError("--restart continues a solve on the field's own grid: add --resolution field")
    checkpoint = args.out / CHECKPOINT_NAME
    with run_folder(args.out) as folder:
        field = load_kinematics(args, n_classes=len(classes))
        configuration = {
            "command": "mixture",
            "classes": classes.description,
            "sizes": classes.sizes.tolist(),
            "fractions": classes.fractions.tolist(),
            "diffusion": args.diffusion,
            **model_configuration(model),
            "t_end": args.t_end,
            "restart": args.restart,
            "scheme": args.scheme,
            "resolution": args.resolution,
            "accuracy": args.accuracy if adapted else None,
        }
        if args.t_end is None:
            result = steady_mixture(
                field, classes, model=model, scheme=args.scheme, estimate_error=args.estimate_error, callback=print_newton_step,
                resolution=args.resolution, accuracy=args.accuracy, checkpoint=None if adapted else checkpoint, resume=args.restart,
            )  # fmt: skip
            title = "steady state"
        else:
            result = evolve_mixture(
                field,
                classes,
                None,
                args.t_end,
                dt=args.dt,
                model=model,
                scheme=args.scheme,
                progress=True,
                resolution=args.resolution,
                accuracy=args.accuracy,
                checkpoint=None if adapted else checkpoint,
                resume=args.restart,
            )
            configuration["dt"] = args.dt
            title = f"after {args.t_end:g} s"
        metadata = folder_metadata(folder, configuration, field)
        summary = result.write(folder.path, metadata, title=title)
    checkpoint.unlink(missing_ok=True)
    if result.info.get("resumed_from_step"):
        print(f"resumed from step {result.info['resumed_from_step']} of {checkpoint}")
    print(f"{len(classes)} classes ({classes.description}), {title}")
    if result.info.get("resolution") == "auto":
        solved = " × ".join(map(str, result.field.shape))
        data = " × ".join(map(str, result.info["data_shape"]))
        print(f"solved on {solved}" + (" (the field's own grid met the accuracy)" if solved == data else f" (the field's {data} refined)"))
    estimates = result.estimates
    for k, entry in enumerate(summary["classes"]):
        size, fraction, error = entry["size"], entry["bed_fraction"], entry["inventory_error"]
        accuracy = ""
        if estimates:
            e = estimates[k]
            accuracy = f", estimated error L1 {e.l1:.1e}, width x {100 * e.relative_std_x:.1f} %, z {100 * e.relative_std_z:.1f} %"
        print(f"  s = {size:<8.4g} bed fraction {fraction:.4f}, inventory error {error:.1e}{accuracy}")
    d50 = summary["d50_range"]
    print(f"local d50 {d50[0]:.4g} … {d50[1]:.4g}")
    x, z = summary["largest_mean_size_at"]
    print(
        f"mean size {summary['mean_size_range'][0]:.4g} … {summary['mean_size_range'][1]:.4g}, largest at (x, z) = "
        f"({x:.3f}, {z:.3f}) m; max |Σφ − 1| = {summary['sum_error']:.1e}, min φ = {summary['min_fraction']:.1e}"
    )
    print(f"wrote {args.out}/summary.json, {', '.join(summary['files'].values())}")
    return 0
