"""SuperLU's triangular sweeps or popbal's compiled ones: the mixture preconditioner's multi-column solves (issue 21).

The mixture's preconditioner (:class:`popbal.mixture.linear.ClassPreconditioner`) applies one factorised
own-class operator to all classes of a size group at once, a multi-column solve. On the default
248 × 50 field with log-normal classes (median 1, σ = 0.3 of ln s) the groups hold 4, 16 and 64 classes for 16,
64 and 256 classes. This script applies the preconditioner of the well-mixed state to random right-hand sides
at popbal's thread settings (:mod:`popbal.threads`, :mod:`popbal.numerics.solver_threads`), with every group's
columns solved by SuperLU's own solve, by popbal's compiled sweeps over the same factors
(:func:`popbal.numerics.sparse_lu._lu_sweeps`), and at popbal's default (compiled from
:data:`popbal.numerics.sparse_lu.COMPILED_SOLVE_COLUMNS` columns on), by setting that threshold. It reports the
median and minimum wall time of ``REPEATS`` applications per setting, interleaved so that a change in the
machine's load touches every setting alike, and the largest relative difference of each answer from SuperLU's
(round-off: the same factors, swept in another order).

Run: ``python validation/bench_lu_block.py [--classes 16,64,256] [--conditions TEXT]`` (about a minute on 2 cores).
Writes ``validation/results/bench_lu_block.md``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
from provenance import add_conditions_argument, provenance, with_provenance_line

import popbal
from popbal.io.atomic import write_text_atomic
from popbal.mixture.arguments import mixture_model, mixture_problem, model_of_call
from popbal.mixture.linear import ClassMatrices, ClassPreconditioner
from popbal.mixture.newton import PRECONDITIONER_WIDTH, size_groups
from popbal.mixture.size_classes import size_classes
from popbal.numerics import sparse_lu
from popbal.numerics.sparse_lu import OrderedLU
from popbal.threads import limited_threads

RESULTS = Path(__file__).resolve().parent / "results"
REPEATS = 8


def preconditioner(n_classes: int) -> tuple[ClassPreconditioner, int, int]:
    """The well-mixed default-field preconditioner of ``n_classes`` log-normal classes, its cell and group counts."""
    field = popbal.default_field()
    classes = size_classes(lognormal=(1.0, 0.3), n=n_classes)
    geometry, classes, phi, newton = mixture_problem(field, classes, None, mixture_model(model_of_call(None)))
    state = newton.exchange.evaluate(phi)
    groups = size_groups(np.asarray(classes.sizes), PRECONDITIONER_WIDTH)
    made = ClassPreconditioner(ClassMatrices(geometry), state, 0.0, [OrderedLU() for _ in groups], groups)
    return made, geometry.n_cells, len(groups)


@limited_threads
def measure(n_classes: int) -> list[str]:
    """Table rows for one class count, at popbal's thread settings (those of its solves)."""
    made, n_cells, n_groups = preconditioner(n_classes)
    rng = np.random.default_rng(1)
    cells, inventories = rng.random((n_classes, n_cells)), rng.random(n_classes)
    default = sparse_lu.COMPILED_SOLVE_COLUMNS
    settings = {"SuperLU's solve": 1 << 62, "compiled sweeps": 1, "default": default}
    times: dict[str, list[float]] = {name: [] for name in settings}
    answers = {}
    try:
        for _ in range(REPEATS):
            for name, columns in settings.items():
                sparse_lu.COMPILED_SOLVE_COLUMNS = columns
                start = time.perf_counter()
                answers[name] = made.apply(cells, inventories)[0]
                times[name].append(time.perf_counter() - start)
    finally:
        sparse_lu.COMPILED_SOLVE_COLUMNS = default
    superlu = answers["SuperLU's solve"]
    rows = []
    for name, spent in times.items():
        difference = float(np.abs(answers[name] - superlu).max() / np.abs(superlu).max())
        label = f"default (compiled from {default} columns)" if name == "default" else name
        rows.append(
            f"| {n_classes} | {n_groups} | {n_classes // n_groups} | {label} | {1e3 * np.median(spent):.1f} | {1e3 * min(spent):.1f} | "
            f"{1e3 * np.median(spent) / n_classes:.2f} | {difference:.1e} |"
        )
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--classes", default="16,64,256", help="class counts, comma-separated")
    add_conditions_argument(parser)
    args = parser.parse_args(argv)
    start, load = time.perf_counter(), os.getloadavg()[0]
    lines = [
        "# Mixture preconditioner: SuperLU's triangular sweeps or compiled ones",
        "",
        f"Measured by `validation/bench_lu_block.py` (method in its docstring) on {os.cpu_count()} cores"
        f"{f' ({args.conditions})' if args.conditions else ''}, load average {load:.1f} at the start. Default field "
        "248 × 50, log-normal classes, the well-mixed state's preconditioner; wall time of one application, median "
        f"and minimum of {REPEATS}.",
        "",
        "| classes | groups | classes per group | sweeps | median (ms) | min (ms) | median per class (ms) | max rel. difference from SuperLU's |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for n_classes in (int(text) for text in args.classes.split(",")):
        lines += measure(n_classes)
        print(lines[-1], flush=True)
    lines += ["", f"In all {time.perf_counter() - start:.0f} s; load average {os.getloadavg()[0]:.1f} at the end."]
    text = with_provenance_line("\n".join(lines) + "\n", provenance(__file__))
    write_text_atomic(RESULTS / "bench_lu_block.md", text)
    print(text)


if __name__ == "__main__":
    main()
