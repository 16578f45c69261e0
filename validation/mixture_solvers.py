"""The iterations of the corrected mixture steady state, side by side (issue 21, part 3).

Run: ``python validation/mixture_solvers.py`` (about 10 minutes on 2 shared cores). Writes
``validation/results/mixture_solvers.md``: for each candidate
(:class:`popbal.mixture.correction.CorrectedIteration`) on two problems, the Newton
and corrected-iteration steps, GMRES iterations, wall and CPU time with the 1-min
load, the final residual, the estimated distance from the corrected fixed point,
the mixture invariants (Σφ = 1, inventories, min φ) and the largest class L1
distance of its converged state from the default candidate's; then the default
call with its error estimate, with and without the coarse grid solved first.

Problems: 8 log-normal classes (median 1, σ = 0.3) on the default field's grid
twice as coarse (124 × 25), where the Picard iteration contracts at 0.97, and
16 classes on the default field (248 × 50). Default model (c, τ = 1 ms, fick,
harmonic scaling). Every candidate is meant to stop within ``PICARD_TOLERANCE`` (L1)
of the fixed point, so two of them may differ by up to twice that; the fixed point
itself is the default iteration run to :data:`REFERENCE_TOLERANCE`, and each row's
true distance from it is reported beside its own estimate.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"

#: (label, method, exponential-fitting start tolerance)
CANDIDATES = (
    ("Picard + Anderson, full exponential-fitting start (the previous default)", "picard", 1e-13),
    ("defect correction (one frozen-Jacobian Newton step per correction)", "defect", 1e-6),
    ("Newton on the corrected system, full exponential-fitting start", "newton", 1e-13),
    ("Newton on the corrected system, start to 1e-6 (default)", "newton", 1e-6),
    ("Newton on the corrected system, start to 1e-4", "newton", 1e-4),
)
DEFAULT_LABEL = CANDIDATES[3][0]
#: (label, classes, coarse grid of the default field?)
PROBLEMS = (("8 classes, 124 × 25", 8, True), ("16 classes, 248 × 50", 16, False))
#: Newton steps allowed per solve (the defect correction needs hundreds on the coarse grid).
MAX_ITERATIONS = 400
#: Distance from the fixed point (L1) of the reference state that stands for the fixed point itself.
REFERENCE_TOLERANCE = 1e-10


def machine() -> str:
    """Cores and load of this machine, for a report."""
    load = os.getloadavg()
    return f"{os.cpu_count()} cores, load average {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} over 1 / 5 / 15 min"


def class_l1(field, phi: np.ndarray, reference: np.ndarray) -> float:
    """Largest ``∫|φ_k − φ_k,ref| dA / ∫φ_k,ref dA`` over the classes."""
    area = np.where(field.grid.mask, field.grid.cell_area, 0.0)[..., None]
    return float(np.max((np.abs(phi - reference) * area).sum(axis=(0, 1)) / (reference * area).sum(axis=(0, 1))))


def run(field, classes, iteration, estimate_error: bool, **options) -> dict:
    """One steady state: its counts, times, invariants and fractions."""
    from popbal.mixture import steady_mixture

    load = os.getloadavg()[0]
    start, cpu = time.perf_counter(), time.process_time()
    state = steady_mixture(
        field, classes, iteration=iteration, estimate_error=estimate_error, max_iterations=MAX_ITERATIONS, resolution="field", **options
    )
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return {
        "load": load,
        "wall": wall,
        "cpu": cpu,
        "newton": state.iterations,
        "steps": state.info["picard_steps"],
        "krylov": state.info["krylov_iterations"],
        "residual": state.residual,
        "error": state.info["picard_error"],
        "sum": state.sum_error,
        "inventory": float(state.inventory_error.max()),
        "min": state.min_fraction,
        "estimate": max((e.l1 for e in state.error_estimate), default=float("nan")),
        "phi": state.phi,
    }


def report() -> str:
    import popbal
    from popbal.mixture import size_classes, steady_mixture
    from popbal.mixture.correction import PICARD_TOLERANCE, CorrectedIteration
    from popbal.numerics.accuracy import second_resolution_field

    steady_mixture(popbal.perpetual_avalanche((31, 6)), [1.0, 2.0], [0.5, 0.5], resolution="field")  # compiled kernels loaded
    start = machine()
    lines = [
        "# Corrected mixture steady state: the iterations side by side",
        "",
        f"Measured by `validation/mixture_solvers.py` on shared cores (at the start: {start}; each row gives",
        "the 1-min load when it started; CPU time is the cost measure on a loaded machine). Default model",
        "(τ = 1 ms, fick, harmonic scaling), log-normal classes (median 1, σ = 0.3 of ln s), well-mixed start,",
        "one BLAS thread. `steps`: Picard steps (`picard`) or Newton steps on the corrected system; `Newton`: all",
        "Newton steps, the exponentially fitted start and the final frozen solve included. `distance`: the",
        f"estimated L1 distance from the corrected fixed point (each stops below {PICARD_TOLERANCE:g}); `true distance`:",
        f"the largest class L1 distance from the fixed point itself (the default iteration run to {REFERENCE_TOLERANCE:g});",
        "`vs default`: the largest class L1 distance of the converged state from the default candidate's.",
    ]
    verdicts = []
    default_field = popbal.default_field()
    for title, n, coarse in PROBLEMS:
        field = second_resolution_field(default_field)[0] if coarse else default_field
        classes = size_classes(lognormal=(1.0, 0.3), n=n)
        fixed_point = run(field, classes, CorrectedIteration(), estimate_error=False, picard_tolerance=REFERENCE_TOLERANCE)
        print(f"{title}: fixed point in {fixed_point['steps']} Newton steps, {fixed_point['cpu']:.1f} s CPU", flush=True)
        rows = {}
        for label, method, start_tolerance in CANDIDATES:
            rows[label] = run(field, classes, CorrectedIteration(method, start_tolerance), estimate_error=False)
            r = rows[label]
            print(f"{title}, {label}: {r['cpu']:.1f} s CPU, {r['steps']} steps, distance {r['error']:.1e}", flush=True)
        reference = rows[DEFAULT_LABEL]["phi"]
        lines += [
            "",
            f"## {title}, without error estimate",
            "",
            "| candidate | load | wall (s) | CPU (s) | steps | Newton | GMRES | residual | distance | true distance "
            "| max Σφ error | max inventory error | min φ | vs default |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for label, r in rows.items():
            difference = class_l1(field, r["phi"], reference)
            true = class_l1(field, r["phi"], fixed_point["phi"])
            verdicts.append((f"{title}, {label}", true <= PICARD_TOLERANCE, true <= r["error"]))
            lines.append(
                f"| {label} | {r['load']:.2f} | {r['wall']:.1f} | {r['cpu']:.1f} | {r['steps']} | {r['newton']} | {r['krylov']} "
                f"| {r['residual']:.1e} | {r['error']:.1e} | {true:.1e} | {r['sum']:.1e} | {r['inventory']:.1e} | {r['min']:.1e} "
                f"| {difference:.1e} |"
            )
        lines += [
            "",
            f"The fixed point: {fixed_point['steps']} Newton steps on the corrected system, {fixed_point['cpu']:.1f} s CPU, "
            f"estimated distance {fixed_point['error']:.1e}.",
        ]
    classes = size_classes(lognormal=(1.0, 0.3), n=16)
    calls = (
        ("previous default (Picard, full start), estimate from well mixed", CorrectedIteration("picard", 1e-13)),
        ("default; the estimate's coarse solve starts from this answer", CorrectedIteration()),
        ("coarse grid of the estimate first, its answer prolonged as the start", CorrectedIteration(coarse_start=True)),
    )
    lines += [
        "",
        "## The default call with its error estimate, 16 classes, 248 × 50 (and 124 × 25)",
        "",
        "| variant | load | wall (s) | CPU (s) | Newton (fine grid) | GMRES (fine grid) | residual | distance "
        "| largest estimated class L1 error | vs default |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    rows = {label: run(default_field, classes, iteration, estimate_error=True) for label, iteration in calls}
    reference = rows[calls[1][0]]["phi"]
    for label, r in rows.items():
        difference = class_l1(default_field, r["phi"], reference)
        print(f"default call, {label}: {r['cpu']:.1f} s CPU", flush=True)
        lines.append(
            f"| {label} | {r['load']:.2f} | {r['wall']:.1f} | {r['cpu']:.1f} | {r['newton']} | {r['krylov']} | {r['residual']:.1e} "
            f"| {r['error']:.1e} | {r['estimate']:.2e} | {difference:.1e} |"
        )
    within = [label for label, ok, _ in verdicts if ok]
    outside = [label for label, ok, _ in verdicts if not ok]
    understated = [label for label, _, bound in verdicts if not bound]
    lines += [
        "",
        f"Within {PICARD_TOLERANCE:g} (L1) of the fixed point: {len(within)} of {len(verdicts)} runs"
        + (f"; not: {'; '.join(outside)}" if outside else "")
        + ". The estimated distance bounds the true one in "
        + f"{len(verdicts) - len(understated)} of {len(verdicts)} runs"
        + (f"; it understates it in: {'; '.join(understated)}" if understated else "")
        + f". At the end: {machine()}.",
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    sys.path.insert(0, str(HERE))
    from provenance import provenance, with_provenance_line

    from popbal.io.atomic import write_text_atomic

    text = report()
    write_text_atomic(RESULTS / "mixture_solvers.md", with_provenance_line(text, provenance(__file__)))
    print(f"wrote {RESULTS / 'mixture_solvers.md'}")


if __name__ == "__main__":
    main()
