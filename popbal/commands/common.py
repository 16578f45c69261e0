"""Arguments shared by the command-line subcommands."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from popbal.closures import CLOSURES, DEFAULT_CORRELATION_TIME, DEFAULT_DRAG_RATE
from popbal.fields.default import default_field
from popbal.fields.kinematic import KinematicField
from popbal.fields.perpetual_avalanche import perpetual_avalanche

#: The paper's five intruder sizes s/s̄ (its fig. 3).
PAPER_SIZE_RATIOS = (4.9, 3.4, 2.1, 1.6, 1.2)


def grid_shape(text: str) -> tuple[int, int]:
    """Parse ``NXxNZ`` (e.g. ``248x50``)."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text)
    if not match or min(int(match[1]), int(match[2])) < 1:
        raise argparse.ArgumentTypeError(f"grid must look like NXxNZ with positive integers, e.g. 248x50; got {text!r}")
    return int(match[1]), int(match[2])


def number_list(text: str, what: str = "values") -> list[float]:
    """Parse comma-separated numbers, e.g. ``1,2`` or ``0.5,0.5`` (at least one)."""
    try:
        values = [float(item) for item in text.split(",") if item.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} must be numbers separated by commas, got {text!r}") from None
    if not values:
        raise argparse.ArgumentTypeError(f"{what}: expected at least one number, got {text!r}")
    return values


def positive_list(text: str, what: str = "values") -> list[float]:
    """Parse comma-separated numbers that must all be > 0."""
    values = number_list(text, what)
    if min(values) <= 0:
        raise argparse.ArgumentTypeError(f"{what} must be > 0, got {text!r}")
    return values


def ratio_list(text: str) -> list[float]:
    """Parse a comma-separated list of size ratios (each > 0)."""
    return positive_list(text, "size ratios")


def add_ratio_argument(parser: argparse.ArgumentParser) -> None:
    """``--ratio R[,R...]``: intruder sizes s/s̄, the paper's five by default."""
    parser.add_argument(
        "--ratio", type=ratio_list, default=list(PAPER_SIZE_RATIOS), metavar="R[,R...]",
        help="intruder sizes s/s̄ (default: the paper's 4.9,3.4,2.1,1.6,1.2)",
    )


def add_field_arguments(parser: argparse.ArgumentParser) -> None:
    """``--grid`` / ``--field`` choose the kinematics (default: the stored default field)."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--grid", type=grid_shape, metavar="NXxNZ", help="analytic perpetual avalanche on this grid")
    group.add_argument("--field", type=Path, metavar="FILE", help="kinematic field saved by popbal (VTU)")


def add_model_arguments(parser: argparse.ArgumentParser) -> None:
    """``--c``, ``--tau`` and ``--closure``."""
    parser.add_argument("--c", type=float, default=DEFAULT_DRAG_RATE, help="drag rate c, 1/s (default %(default)s)")
    parser.add_argument("--tau", type=float, default=DEFAULT_CORRELATION_TIME, help="correlation time, s (default %(default)s)")
    parser.add_argument("--closure", choices=CLOSURES, default="fick", help="diffusion closure (default %(default)s)")


def load_kinematics(args: argparse.Namespace) -> KinematicField:
    """The field chosen by ``--grid`` / ``--field``."""
    from popbal.io.field_files import load_field

    if getattr(args, "field", None) is not None:
        return load_field(args.field)
    if getattr(args, "grid", None) is not None:
        return perpetual_avalanche(args.grid)
    return default_field()


def model_configuration(args: argparse.Namespace) -> dict:
    """The model parameters of a run, for its metadata."""
    return {"c": args.c, "tau": args.tau, "closure": args.closure}
