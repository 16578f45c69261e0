"""Independent solves on one thread or side by side: the mixture preconditioner's groups and face loops, the intruder's sizes (issue 21).

The preconditioner (:class:`popbal.mixture.linear.ClassPreconditioner`) factorises and solves one own-class
operator per group of classes; SuperLU releases the GIL, so the groups run on
:func:`popbal.numerics.solver_threads.solver_threads` threads (numba's count), and so do the ranges of faces of the
exchange's two compiled face loops (:func:`popbal.mixture.kernels.on_face_ranges`). This script measures, on the
default 248 × 50 field with log-normal classes (median 1, σ = 0.3 of ln s), with that count and with every task
held on the calling thread (``solver_threads`` replaced by one), interleaved so that the host's drift touches
both alike:

1. the well-mixed state's preconditioner: one factorisation and one application to random right-hand sides,
   median of :data:`REPEATS`;
2. the exchange evaluation (common drifts, fluxes and Jacobian factors) and one Jacobian product of a varied
   composition, median of :data:`REPEATS`;
3. the default call ``steady_mixture(default_field(), size_classes(lognormal=(1, 0.3), n=N))`` (corrected scheme,
   error estimate), median and range of :data:`CALL_REPEATS`: wall and CPU time, the time in preconditioner
   solves and factorisations, GMRES iterations, and the largest difference of the class maps between the two
   settings (the groups' arithmetic does not depend on the thread, so it is round-off);
4. ``steady_intruder`` of the five sizes of the paper's figure 3 (:data:`INTRUDER_SIZES`) on the default field and on
   the specification model's field, whose sizes :func:`popbal.steady_intruder` solves side by side: wall and CPU
   time, median and range of :data:`INTRUDER_REPEATS`, and the largest difference of the densities;
5. ``evolve_intruder(default_field(), 4.9, 10 s, dt=0.05 s)``, whose error estimate's second run goes beside the
   answer's: the same measures.

Run: ``python validation/bench_solver_threads.py [--classes 16,64] [--conditions TEXT]`` (about 7 minutes on 2
cores). Writes ``validation/results/bench_solver_threads.md``.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from provenance import add_conditions_argument, provenance, with_provenance_line

import popbal
from popbal.fields.perpetual_avalanche import SPECIFICATION_PRESSURE
from popbal.io.atomic import write_text_atomic
from popbal.mixture import MixtureState, steady_mixture
from popbal.mixture.arguments import mixture_model, mixture_problem, model_of_call
from popbal.mixture.linear import ClassMatrices, ClassPreconditioner
from popbal.mixture.newton import PRECONDITIONER_WIDTH, size_groups
from popbal.mixture.size_classes import size_classes
from popbal.numerics import solver_threads
from popbal.numerics.sparse_lu import OrderedLU
from popbal.threads import limited_threads

RESULTS = Path(__file__).resolve().parent / "results"
REPEATS = 8
CALL_REPEATS = 3
INTRUDER_REPEATS = 5
INTRUDER_SIZES = (4.9, 3.4, 2.1, 1.6, 1.2)
#: The two settings: the library's thread count, and the groups on the calling thread.
THREADED = solver_threads.solver_threads


def _settings() -> dict[str, Callable[[], int]]:
    return {f"{THREADED()} threads (default)": THREADED, "1 thread": lambda: 1}


def _interleaved(repeats: int) -> Iterator[str]:
    """The settings' names, ``repeats`` times in turn, each one's thread count in force while the caller runs it;
    the library's own restored at the end."""
    try:
        for _ in range(repeats):
            for name, count in _settings().items():
                solver_threads.solver_threads = count
                yield name
    finally:
        solver_threads.solver_threads = THREADED


def _difference(answer: np.ndarray, first: np.ndarray) -> float:
    """Largest difference of ``answer`` from ``first``, relative to ``first``'s largest value."""
    return float(np.abs(answer - first).max() / np.abs(first).max())


@limited_threads
def preconditioner_rows(n_classes: int) -> list[str]:
    """Median factorisation and application times of the well-mixed preconditioner in both settings."""
    field = popbal.default_field()
    classes = size_classes(lognormal=(1.0, 0.3), n=n_classes)
    geometry, classes, phi, newton = mixture_problem(field, classes, None, mixture_model(model_of_call(None)))
    state = newton.exchange.evaluate(phi)
    groups = size_groups(np.asarray(classes.sizes), PRECONDITIONER_WIDTH)
    rng = np.random.default_rng(1)
    cells, inventories = rng.random(phi.shape), rng.random(n_classes)
    factorise: dict[str, list[float]] = {name: [] for name in _settings()}
    apply: dict[str, list[float]] = {name: [] for name in _settings()}
    answers = {}
    for name in _interleaved(REPEATS):
        start = time.perf_counter()
        made = ClassPreconditioner(ClassMatrices(geometry), state, 0.0, [OrderedLU() for _ in groups], groups)
        factorise[name].append(time.perf_counter() - start)
        start = time.perf_counter()
        answers[name] = made.apply(cells, inventories)[0]
        apply[name].append(time.perf_counter() - start)
    first = next(iter(answers.values()))
    return [
        f"| {n_classes} | {len(groups)} | {name} | {1e3 * np.median(factorise[name]):.0f} | "
        f"{1e3 * np.median(apply[name]):.1f} | {_difference(answers[name], first):.1e} |"
        for name in _settings()
    ]


@limited_threads
def face_loop_rows(n_classes: int) -> list[str]:
    """Median times of one exchange evaluation and one Jacobian product in both settings, and their differences."""
    field = popbal.default_field()
    classes = size_classes(lognormal=(1.0, 0.3), n=n_classes)
    _, _, phi, newton = mixture_problem(field, classes, None, mixture_model(model_of_call(None)))
    rng = np.random.default_rng(2)
    phi = phi * (1.0 + 0.3 * rng.random(phi.shape))
    phi /= phi.sum(axis=0)  # a composition that varies from cell to cell, as during a solve
    exchange = newton.exchange
    guess = exchange.evaluate(phi).drift
    x = rng.standard_normal(phi.shape)
    times: dict[str, dict[str, list[float]]] = {name: {"evaluation": [], "product": []} for name in _settings()}
    answers = {}
    for name in _interleaved(REPEATS):
        start = time.perf_counter()
        state = exchange.evaluate(phi, guess)
        times[name]["evaluation"].append(time.perf_counter() - start)
        start = time.perf_counter()
        product = exchange.jacobian_product(state, x)
        times[name]["product"].append(time.perf_counter() - start)
        answers[name] = (state.residual, product)
    first = next(iter(answers.values()))
    pairs = n_classes * exchange.geometry.n_faces
    return [
        f"| {n_classes} | {pairs} | {name} | {1e3 * np.median(entry['evaluation']):.1f} | {1e3 * np.median(entry['product']):.2f} | "
        f"{max(_difference(answers[name][0], first[0]), _difference(answers[name][1], first[1])):.1e} |"
        for name, entry in times.items()
    ]


def _call(n_classes: int) -> tuple[MixtureState, float, float]:
    start, cpu = time.perf_counter(), time.process_time()
    state = steady_mixture(popbal.default_field(), size_classes(lognormal=(1.0, 0.3), n=n_classes))
    return state, time.perf_counter() - start, time.process_time() - cpu


def _spread(values: list[float]) -> str:
    return f"{np.median(values):.2f} ({min(values):.2f}–{max(values):.2f})"


def call_rows(n_classes: int) -> list[str]:
    """The default call in both settings, interleaved: medians and ranges, and the answers' difference."""
    records: dict[str, dict[str, list[float]]] = {name: {} for name in _settings()}
    answers: dict[str, MixtureState] = {}
    for name in _interleaved(CALL_REPEATS):
        state, wall, cpu = _call(n_classes)
        timings = state.info["timings"]
        for key, value in (
            ("wall", wall),
            ("cpu", cpu),
            ("solves", timings["preconditioner_solves"]),
            ("factorisations", timings["factorisation"]),
            ("gmres", float(state.info["krylov_iterations"])),
        ):
            records[name].setdefault(key, []).append(value)
        answers[name] = state
    first = next(iter(answers.values()))
    rows = []
    for name, entry in records.items():
        difference = float(np.abs(answers[name].phi - first.phi).max())
        rows.append(
            f"| {n_classes} | {name} | {_spread(entry['wall'])} | {_spread(entry['cpu'])} | {_spread(entry['solves'])} | "
            f"{_spread(entry['factorisations'])} | {int(np.median(entry['gmres']))} | {difference:.1e} |"
        )
    return rows


def _timed_rows(label: str, run: Callable[[], Any], values: Callable[[Any], np.ndarray]) -> list[str]:
    """``run()`` in both settings, interleaved, :data:`INTRUDER_REPEATS` times: rows of the median and range of wall and
    CPU time, and the largest difference of ``values(answer)`` from the first setting's, relative to its largest."""
    times: dict[str, dict[str, list[float]]] = {name: {"wall": [], "cpu": []} for name in _settings()}
    answers = {}
    for name in _interleaved(INTRUDER_REPEATS):
        start, cpu = time.perf_counter(), time.process_time()
        answers[name] = values(run())
        times[name]["wall"].append(time.perf_counter() - start)
        times[name]["cpu"].append(time.process_time() - cpu)
    first = next(iter(answers.values()))
    return [
        f"| {label} | {name} | {_spread(entry['wall'])} | {_spread(entry['cpu'])} | {_difference(answers[name], first):.1e} |"
        for name, entry in times.items()
    ]


def intruder_rows() -> list[str]:
    """``steady_intruder`` of :data:`INTRUDER_SIZES` in both settings, interleaved, on two fields."""
    specification = popbal.perpetual_avalanche((248, 50), **SPECIFICATION_PRESSURE)
    towards_lower = popbal.KineticStressSegregation("lower")
    default = popbal.default_field()
    return _timed_rows(
        "default field", lambda: popbal.steady_intruder(default, INTRUDER_SIZES), lambda result: result.density
    ) + _timed_rows(
        "specification model",
        lambda: popbal.steady_intruder(specification, INTRUDER_SIZES, segregation=towards_lower),
        lambda result: result.density,
    )


def evolution_rows() -> list[str]:
    """``evolve_intruder`` with its error estimate in both settings, interleaved."""
    field = popbal.default_field()
    return _timed_rows("default field", lambda: popbal.evolve_intruder(field, 4.9, 10.0, dt=0.05), lambda run: run.densities)


def _section(title: str, columns: list[str]) -> list[str]:
    """A report section's heading and table header."""
    return ["", f"## {title}", "", "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--classes", default="16,64", help="class counts of the default call, comma-separated")
    add_conditions_argument(parser)
    args = parser.parse_args(argv)
    counts = [int(text) for text in args.classes.split(",")]
    start, load = time.perf_counter(), os.getloadavg()[0]
    steady_mixture(popbal.perpetual_avalanche((31, 6)), size_classes(lognormal=(1.0, 0.3), n=4))  # compiled kernels loaded
    lines = [
        "# Independent solves on one thread or side by side: the mixture preconditioner's groups, the intruder's sizes and runs",
        "",
        f"Measured by `validation/bench_solver_threads.py` (method in its docstring) on {os.cpu_count()} cores"
        f"{f' ({args.conditions})' if args.conditions else ''}, load average {load:.1f} at the start. Default field "
        "248 × 50, log-normal classes (median 1, σ = 0.3 of ln s).",
    ]
    lines += _section(
        f"The well-mixed preconditioner (median of {REPEATS})",
        ["classes", "groups", "setting", "factorisation (ms)", "application (ms)", "max rel. difference"],
    )
    for n_classes in sorted(set(counts) | {256}):
        lines += preconditioner_rows(n_classes)
        print("\n".join(lines[-2:]), flush=True)
    lines += _section(
        f"The exchange's face loops at a varied composition (median of {REPEATS})",
        ["classes", "face-class pairs", "setting", "evaluation (ms)", "Jacobian product (ms)", "max rel. difference"],
    )
    for n_classes in sorted(set(counts) | {4, 256}):
        lines += face_loop_rows(n_classes)
        print("\n".join(lines[-2:]), flush=True)
    lines += _section(
        f"The default call `steady_mixture(default_field(), classes)` (median and range of {CALL_REPEATS}, interleaved)",
        ["classes", "setting", "wall (s)", "CPU (s)", "preconditioner solves (s)", "factorisations (s)", "GMRES", "max difference of φ"],
    )
    for n_classes in counts:
        lines += call_rows(n_classes)
        print("\n".join(lines[-2:]), flush=True)
    timed = ["field", "setting", "wall (s)", "CPU (s)"]
    lines += _section(
        f"`steady_intruder(field, {list(INTRUDER_SIZES)})` (median and range of {INTRUDER_REPEATS}, interleaved)",
        timed + ["max rel. difference of the densities"],
    )
    lines += intruder_rows()
    print("\n".join(lines[-4:]), flush=True)
    lines += _section(
        f"`evolve_intruder(default_field(), 4.9, 10.0, dt=0.05)` with its estimate (median and range of {INTRUDER_REPEATS}, interleaved)",
        timed + ["max rel. difference of the snapshots"],
    )
    lines += evolution_rows()
    print("\n".join(lines[-2:]), flush=True)
    lines += [
        "",
        "The preconditioner parts are the fine grid's (the estimate's coarser solve is in the wall and CPU times); CPU time "
        "adds both threads' time. The face loops' differences compare the residual and the product.",
        "",
        f"In all {time.perf_counter() - start:.0f} s; load average {os.getloadavg()[0]:.1f} at the end.",
    ]
    text = with_provenance_line("\n".join(lines) + "\n", provenance(__file__))
    write_text_atomic(RESULTS / "bench_solver_threads.md", text)
    print(text)


if __name__ == "__main__":
    main()
