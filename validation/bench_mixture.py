"""Benchmark and accuracy study of the mixture solver (issues 4, 14 and 21).

Run: ``python validation/bench_mixture.py [--classes 4,16,64,256] [--skip-convergence] [--skip-scaling]``
(about 30 minutes on 2 shared cores with 256 classes). Writes

* ``validation/results/mixture_convergence.md`` (unless ``--skip-convergence``): the 1D
  column against its exact zero-flux states (fick and ito, class and common diffusion,
  harmonic and power-law scalings, both directions), with the observed orders, and the
  intruder limit against :func:`popbal.steady_intruder`;
* ``validation/results/bench_mixture.md``: for 4, 16, 64 and 256 log-normal classes
  (median 1, σ = 0.3 of ln s) on the default 248 × 50 field, default c, τ and closures,
  from a well-mixed start, each case in a fresh process: the default call
  ``steady_mixture(field, classes)`` (corrected scheme and its error estimate) at popbal's
  default BLAS thread setting and at ``POPBAL_BLAS_THREADS=1``, beside the fast path
  (exponential fitting, no estimate); wall and CPU time with the core count and the load
  of each row, Newton and GMRES iterations, invariants, where the time goes, peak memory,
  the fitted growth of the cost with N and issue 21's targets. The file is rewritten after
  each class count, so the smaller counts are kept if a long run is stopped.

``python validation/bench_mixture.py --threads`` runs only the earlier thread comparison
(issue 21: the default call with 16 classes and ``steady_intruder(default_field(), [4.9, 1.2])``
at popbal's default, at ``POPBAL_BLAS_THREADS=1`` and at the BLAS library's default threads,
``POPBAL_BLAS_THREADS=none``) and prints it, with the core count and the load.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"

CLASS_COUNTS = (4, 16, 64, 256)
#: Issue 21's targets for the default call: wall time (s) per number of classes, and peak memory (MB) at 256 classes.
TARGET_SECONDS = {16: 5.0, 64: 20.0, 256: 90.0}
TARGET_PEAK_MB = 8000.0
COLUMN_CELLS = (10, 20, 40, 80, 160)
BIDISPERSE, TRIDISPERSE = ((1.0, 2.0), (0.5, 0.5)), ((1.0, 1.5, 2.5), (0.3, 0.4, 0.3))
#: (mixture, diffusion, closure, scaling exponent, direction of large grains)
COLUMN_CASES = (
    (BIDISPERSE, "class", "fick", 1.0, "lower"),
    (BIDISPERSE, "common", "fick", 1.0, "lower"),
    (TRIDISPERSE, "class", "fick", 1.0, "higher"),
    (TRIDISPERSE, "common", "fick", 1.0, "higher"),
    (BIDISPERSE, "class", "ito", 1.0, "lower"),
    (TRIDISPERSE, "common", "ito", 1.0, "higher"),
    (TRIDISPERSE, "class", "fick", 0.5, "lower"),
    (BIDISPERSE, "common", "fick", 1.5, "higher"),
    (TRIDISPERSE, "class", "ito", 1.5, "higher"),
)
COLUMN_C, COLUMN_TAU, COLUMN_DEPTH = 22.0, 0.02, 0.1
INTRUDER_RATIOS = (0.5, 2.0, 3.4)
#: ``POPBAL_BLAS_THREADS`` of the thread comparison: popbal's default (unset), one thread, the library's default
THREAD_SETTINGS = (None, "1", "none")
THREAD_LABELS = {None: "popbal's default", "1": "POPBAL_BLAS_THREADS=1", "none": "BLAS library default (POPBAL_BLAS_THREADS=none)"}
THREAD_INTRUDER_RATIOS = (4.9, 1.2)


def machine() -> str:
    """Cores and load of this machine, for a report."""
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    load = os.getloadavg()
    return f"{os.cpu_count()} cores ({usable} usable by this process), load average {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} over 1 / 5 / 15 min"


def blas_pools() -> list[int]:
    """Thread counts of the loaded BLAS libraries, as set now."""
    import threadpoolctl

    return [pool["num_threads"] for pool in threadpoolctl.threadpool_info() if pool["user_api"] == "blas"]


def peak_rss_mb() -> float:
    """Peak resident set size of this process, MB (``VmHWM``)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return float(line.split()[1]) / 1024
    raise RuntimeError("no VmHWM in /proc/self/status")


def steady_case(n_classes: int, scheme: str = "corrected") -> dict:
    """One steady state with ``n_classes`` log-normal classes on the default field, in this process.

    ``corrected``: the default call (corrected scheme and its error estimate);
    ``exponential_fitting``: the first-order scheme without an estimate (issue 14's path);
    ``field``: the corrected scheme and its estimate on the field's own grid (``resolution="field"``, the default
    before issue 21's adapted grids became it).
    """
    import popbal
    from popbal.mixture import size_classes, steady_mixture

    field = popbal.default_field()
    baseline = peak_rss_mb()
    load = os.getloadavg()[0]
    inside: list[list[int]] = []
    start, cpu = time.perf_counter(), time.process_time()
    classes = size_classes(lognormal=(1.0, 0.3), n=n_classes)
    options = {} if scheme == "corrected" else {"resolution": "field"}  # the default call: the library's own resolution
    state = steady_mixture(
        field,
        classes,
        scheme="corrected" if scheme == "field" else scheme,
        estimate_error=scheme != "exponential_fitting",
        callback=lambda progress: inside.append(blas_pools()),
        **options,
    )
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return {
        "blas_threads": sorted({n for pools in inside for n in pools}),
        "scheme": scheme,
        "picard": state.info.get("picard_steps", 0),
        "estimated_l1": max((e.l1 for e in state.error_estimate), default=float("nan")),
        "cpu": cpu,
        "classes": n_classes,
        "load": load,
        "wall": wall,
        "newton": state.iterations,
        "krylov": state.info["krylov_iterations"],
        "factorisations": state.info["factorisations"],
        "rejected": state.info["rejected_steps"],
        "residual": state.residual,
        "inventory": float(state.inventory_error.max()),
        "sum": state.sum_error,
        "min": state.min_fraction,
        "timings": state.info["timings"],
        "fine_wall": state.info["wall_time"],
        "grid": "×".join(map(str, state.field.shape)),
        "levels": [level["level"] for level in state.info.get("levels", [])],
        "second_wall": state.info["second_solve"]["wall_time"] if "second_solve" in state.info else float("nan"),
        "baseline": baseline,
        "peak": peak_rss_mb(),
    }


def intruder_case() -> dict:
    """``steady_intruder(default_field(), THREAD_INTRUDER_RATIOS)`` in this process: wall and CPU time, s."""
    import popbal

    field = popbal.default_field()
    load = os.getloadavg()[0]
    start, cpu = time.perf_counter(), time.process_time()
    popbal.steady_intruder(field, list(THREAD_INTRUDER_RATIOS))
    return {"load": load, "wall": time.perf_counter() - start, "cpu": time.process_time() - cpu}


def run_case(n_classes: int, scheme: str = "corrected", threads: str | None = None) -> dict:
    """:func:`steady_case` (``n_classes`` 0: :func:`intruder_case`) in a fresh interpreter.

    ``threads``: ``POPBAL_BLAS_THREADS`` of that process (None: unset, popbal's default); the
    BLAS libraries' own variables are removed, so that popbal's setting alone decides.
    """
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "POPBAL_BLAS_THREADS")
    }
    if threads is not None:
        env["POPBAL_BLAS_THREADS"] = threads
    output = subprocess.run(
        [sys.executable, __file__, "--case", str(n_classes), scheme], env=env, check=True, capture_output=True, text=True
    ).stdout
    result = json.loads(output.strip().splitlines()[-1])
    result["threads"] = threads
    return result


def thread_report() -> str:
    """Markdown table: the default call with 16 classes and the intruder steady state at each thread setting."""
    start = machine()
    rows = []
    for label, classes in (
        ("steady_mixture, 16 classes, default call", 16),
        (f"steady_intruder(default_field(), {list(THREAD_INTRUDER_RATIOS)})", 0),
    ):
        for threads in THREAD_SETTINGS:
            r = run_case(classes, threads=threads)
            pools = "" if classes == 0 else ", ".join(map(str, r["blas_threads"]))
            print(f"{label}, {THREAD_LABELS[threads]}: {r['wall']:.1f} s wall, {r['cpu']:.1f} s CPU (load {r['load']:.2f})", flush=True)
            rows.append(f"| {label} | {THREAD_LABELS[threads]} | {pools} | {r['load']:.2f} | {r['wall']:.1f} | {r['cpu']:.1f} |")
    return "\n".join(
        [
            f"BLAS threads (issue 21), each case in a fresh process; at the start: {start}; at the end: {machine()}.",
            "",
            "| case | BLAS threads | BLAS pools inside the solve | load | wall (s) | CPU (s) |",
            "|---|---|---|---|---|---|",
            *rows,
        ]
    )


def falling_pressure(z: np.ndarray) -> np.ndarray:
    """Kinetic pressure of the column, falling with height, m²/s²."""
    return 5e-3 * np.exp(-z / 0.04)


def convergence_report() -> str:
    """Markdown tables of the column errors and orders and of the intruder-limit distances."""
    from popbal import perpetual_avalanche, steady_intruder
    from popbal.closures import HarmonicScaling, KineticStressSegregation, PowerLawScaling
    from popbal.mixture import steady_mixture
    from popbal.mixture.column import exact_column_fractions, exact_column_inventories
    from popbal.statistics import l1_distance
    from popbal.verification import column_field, observed_order

    lines = [
        "# Mixture solver: exact column states and the intruder limit",
        "",
        "Measured by `validation/bench_mixture.py`.",
        "",
        f"## 1D column at rest, `p = 5e-3 exp(−z/0.04)` m²/s², H = {COLUMN_DEPTH} m, c = {COLUMN_C} 1/s, τ = {COLUMN_TAU} s",
        "",
        "Exact zero-flux states (`popbal.mixture.column`: closed forms for the harmonic scaling with fick, the",
        "zero-flux ODE in ln p integrated to 1e-12 otherwise) with the fractions given at mid-height; the discrete",
        "steady state has the exact inventories. Error: mean |φ − φ_exact| over cells and classes. Direction:",
        "where large grains go along the kinetic-stress gradient (`KineticStressSegregation(towards)`).",
        "",
        "| sizes | diffusion | closure | scaling f | large grains towards | "
        + " | ".join(f"{n} cells" for n in COLUMN_CELLS)
        + " | observed order | max Σφ error |",
        "|---|---|---|---|---|" + "---|" * len(COLUMN_CELLS) + "---|---|",
    ]
    for (sizes, reference), diffusion, closure, exponent, towards in COLUMN_CASES:
        closures = {
            "closure": closure,
            "scaling": HarmonicScaling() if exponent == 1.0 else PowerLawScaling(exponent),
            "segregation": KineticStressSegregation(towards),
        }
        errors, sums = [], []
        for n in COLUMN_CELLS:
            field = column_field(falling_pressure, n, COLUMN_DEPTH)
            arguments = (
                falling_pressure,
                np.array(sizes),
                np.array(reference),
                COLUMN_DEPTH / 2,
                COLUMN_C,
                COLUMN_TAU,
                diffusion,
            )
            inventories = exact_column_inventories(field.grid.z_edges, *arguments, **closures)
            state = steady_mixture(
                field, sizes, inventories / COLUMN_DEPTH, c=COLUMN_C, tau=COLUMN_TAU, diffusion=diffusion,
                estimate_error=False, resolution="field", **closures,
            )  # fmt: skip
            exact = exact_column_fractions(field.z, *arguments, **closures)
            errors.append(float(np.mean(np.abs(state.phi[0] - exact))))
            sums.append(state.sum_error)
        order = observed_order(1.0 / np.array(COLUMN_CELLS), np.array(errors))
        label = f"{sizes} | {diffusion} | {closure} | {'s̄_H/s' if exponent == 1.0 else f'(s̄_H/s)^{exponent:g}'} | {towards}"
        print(f"column {label}: errors {np.array(errors)}, order {order:.3f}")
        lines.append(f"| {label} | " + " | ".join(f"{e:.3e}" for e in errors) + f" | {order:.3f} | {max(sums):.1e} |")
    field = perpetual_avalanche((62, 12))
    lines += [
        "",
        "## Intruder limit on the 62 × 12 perpetual avalanche",
        "",
        "A class of size s with inventory 1e-6 in a bed of size 1 (class diffusion), normalised, against",
        "`steady_intruder(field, s, resolution='field', scheme='exponential_fitting')` (the same face scheme on the",
        "same grid): relative L1 distance (the issue's tolerance is 1e-3).",
        "",
        "| s/s̄ | relative L1 distance |",
        "|---|---|",
    ]
    for ratio in INTRUDER_RATIOS:
        state = steady_mixture(
            field, [1.0, ratio], [1.0 - 1e-6, 1e-6], scheme="exponential_fitting", estimate_error=False, resolution="field"
        )
        density = state.select(1) / field.grid.integrate(state.select(1))
        intruder = steady_intruder(field, ratio, resolution="field", scheme="exponential_fitting")
        distance = l1_distance(field.grid, density, intruder.density)
        print(f"intruder limit s/s̄ = {ratio}: relative L1 distance {distance:.2e}")
        lines.append(f"| {ratio} | {distance:.2e} |")
    return "\n".join(lines) + "\n"


#: (label, scheme, POPBAL_BLAS_THREADS) of each row: the exponential-fitting fast path, the default call (adapted
#: grids, ``resolution="auto"``) at popbal's default thread setting and at one BLAS thread, and the field's own grid
FIELD_LABEL = "field's own grid (resolution='field')"
ROWS = (
    ("exponential fitting, no estimate", "exponential_fitting", None),
    ("default call", "corrected", None),
    ("default call, POPBAL_BLAS_THREADS=1", "corrected", "1"),
    (FIELD_LABEL, "field", None),
)
#: The field-grid row is measured up to this many classes (the default call keeps that grid where it meets the accuracy).
FIELD_MAX_CLASSES = 64


def growth(counts: list[int], values: list[float]) -> float:
    """Exponent p of ``value ∝ N^p`` fitted over the class counts (nan with fewer than two)."""
    if len(counts) < 2:
        return float("nan")
    return float(np.polyfit(np.log(counts), np.log(values), 1)[0])


def scaling_report(class_counts: tuple[int, ...], results: dict[int, dict[str, dict]]) -> str:
    """Markdown tables of the steady-state cost per number of classes (rows of ``results``, each a fresh process)."""
    counts = [n for n in class_counts if n in results]
    lines = [
        "# Mixture steady state: cost against the number of classes",
        "",
        f"Measured by `validation/bench_mixture.py` on a machine of {os.cpu_count()} cores (each row gives the 1-min",
        "load average when it started; popbal's solves run on both cores, so CPU time adds both threads' time and the",
        "wall time on an otherwise idle machine is the cost measure). Default field 248 × 50 (12 400 cells), log-normal classes",
        "(median 1, σ = 0.3 of ln s, truncated at ±3σ), default c, τ, closures (fick, harmonic scaling,",
        "`DEFAULT_SEGREGATION`), well-mixed start, each case in a fresh process. The default call is",
        "`steady_mixture(field, classes)`: adapted grids (`resolution='auto'`), which first solve the field's own grid",
        "with the corrected scheme by Newton on the corrected system from a roughly converged exponentially fitted",
        "start (`validation/results/mixture_solvers.md`) and its error estimate's second solve on 124 × 25, and",
        "refine only if that estimate misses the accuracy (`grid` and `solves` say what it solved). Beside it the",
        "same solve held to the field's grid (`resolution='field'`) and the fast path, exponential fitting alone",
        "without an estimate. BLAS threads: popbal's default (`popbal.threads.DEFAULT_THREADS`) or",
        "`POPBAL_BLAS_THREADS=1`; `BLAS pools` lists the thread counts seen inside the solve.",
        "Peak RSS is that of the fresh process.",
        "",
        "| classes | unknowns | case | grid | solves | BLAS pools | load | wall (s) | CPU (s) | Newton steps (fine) "
        "| corrected steps | GMRES (fine) | second solve wall (s) | residual | max inventory error | max Σφ error | min φ "
        "| largest estimated class L1 error | peak RSS (MB) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for n in counts:
        for label, _, _ in ROWS:
            r = results[n].get(label)
            if r is None:
                continue
            second = r.get("second_wall", float("nan"))
            estimated = "" if np.isnan(r["estimated_l1"]) else f"{r['estimated_l1']:.1e}"
            lines.append(
                f"| {n} | {n * 12400} | {label} | {r.get('grid', '')} | {', '.join(r.get('levels') or ['field'])} "
                f"| {', '.join(map(str, r['blas_threads']))} | {r['load']:.2f} | {r['wall']:.1f} "
                f"| {r['cpu']:.1f} | {r['newton']} | {r['picard']} | {r['krylov']} | {'' if np.isnan(second) else f'{second:.1f}'} "
                f"| {r['residual']:.1e} | {r['inventory']:.1e} | {r['sum']:.1e} | {r['min']:.1e} "
                f"| {estimated} | {r['peak']:.0f} |"
            )
    lines += [
        "",
        "Where the default call's time goes (wall s; the fine grid's parts, linear solves including the",
        "preconditioner solves and the Jacobian products; the second solve whole):",
        "",
        "| classes | exchange evaluations | Jacobian products | factorisations | preconditioner solves | linear solves "
        "| fine grid | second solve | total wall | total CPU |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for n in counts:
        r = results[n].get("default call")
        if r is None:
            continue
        t = r["timings"]
        lines.append(
            f"| {n} | {t['exchange']:.1f} | {t['jacobian']:.1f} | {t['factorisation']:.1f} | {t['preconditioner_solves']:.1f} "
            f"| {t['linear_solves']:.1f} | {r['fine_wall']:.1f} | {r['second_wall']:.1f} | {r['wall']:.1f} | {r['cpu']:.1f} |"
        )
    verdicts = []
    for label in ("default call", "default call, POPBAL_BLAS_THREADS=1"):
        done = [n for n in counts if label in results[n]]
        walls = [results[n][label]["wall"] for n in done]
        cpus = [results[n][label]["cpu"] for n in done]
        parts = []
        for n in done:
            target = TARGET_SECONDS.get(n)
            if target is not None:
                r = results[n][label]
                parts.append(
                    f"{n} classes ≤ {target:.0f} s: {r['wall']:.1f} s wall ({'met' if r['wall'] <= target else 'missed'}; "
                    f"{r['cpu']:.1f} s CPU, load {r['load']:.2f})"
                )
        if 256 in done:
            peak = results[256][label]["peak"]
            parts.append(
                f"peak memory at 256 classes {peak:.0f} MB ({'met' if peak <= TARGET_PEAK_MB else 'missed'}, ≤ {TARGET_PEAK_MB:.0f} MB)"
            )
        parts.append(
            f"wall ∝ N^{growth(done, walls):.2f} and CPU ∝ N^{growth(done, cpus):.2f} over {done[0] if done else ''}–{done[-1] if done else ''} classes"
        )
        verdicts.append(f"* {label}: " + "; ".join(parts) + ".")
    for n in counts:
        target = TARGET_SECONDS.get(n)
        measured = [results[n][label] for label in ("default call", "default call, POPBAL_BLAS_THREADS=1") if label in results[n]]
        if target is None or not measured:
            continue
        best = min(measured, key=lambda r: r["wall"])
        if best["wall"] <= target:
            continue
        t, fast = best["timings"], results[n].get("exponential fitting, no estimate")
        verdicts.append(
            f"* {n} classes missed: best {best['wall']:.1f} s wall ({best['cpu']:.1f} s CPU, load {best['load']:.2f}) against "
            f"{target:.0f} s. Bounded by the per-iteration cost on the fine grid: linear solves {t['linear_solves']:.1f} s wall "
            f"(preconditioner solves {t['preconditioner_solves']:.1f} s, Jacobian products {t['jacobian']:.1f} s), exchange "
            f"evaluations {t['exchange']:.1f} s, factorisations {t['factorisation']:.1f} s, of {best['fine_wall']:.1f} s; the "
            f"second solve {best['second_wall']:.1f} s"
            + (f"; the exponential-fitting fast path alone takes {fast['wall']:.1f} s wall" if fast else "")
            + "."
        )
    on_field = [n for n in counts if FIELD_LABEL in results[n] and "default call" in results[n]]
    if on_field:
        ratios = [(n, results[n]["default call"]["wall"], results[n][FIELD_LABEL]["wall"]) for n in on_field]
        verdicts.append(
            f"* the default call (adapted grids) against the field's own grid (measured up to {FIELD_MAX_CLASSES} classes): "
            + "; ".join(f"{n} classes {auto:.1f} s wall against {field:.1f} s ({auto / field:.2f}×)" for n, auto, field in ratios)
            + "."
        )
    missing = [n for n in class_counts if n not in results]
    lines += [
        "",
        "Targets of issue 21 for the default call with its error estimate, on 2 cores (16 classes ≤ 5 s, 64 ≤ 20 s,",
        f"256 ≤ 90 s and ≤ {TARGET_PEAK_MB / 1000:.0f} GB, cost ∝ N or better):",
        "",
        *verdicts,
        *([f"* not measured: {', '.join(map(str, missing))} classes."] if missing else []),
        "",
        "The load average also counts this run's own earlier rows (their solves run on two threads), so it rises",
        "through a run with nothing else on the machine. The default call and its one-BLAS-thread twin do the same",
        "arithmetic: their difference is how far this machine's speed drifts within minutes.",
        f"At the end: {machine()}.",
    ]
    return "\n".join(lines) + "\n"


def run_scaling(class_counts: tuple[int, ...]) -> None:
    """Measure the rows of :data:`ROWS` for each class count, writing ``bench_mixture.md`` after each count."""
    from provenance import provenance, with_provenance_line

    from popbal.io.atomic import write_text_atomic

    results: dict[int, dict[str, dict]] = {}
    for n in class_counts:
        results[n] = {}
        for label, scheme, threads in ROWS:
            if scheme == "field" and n > FIELD_MAX_CLASSES:
                continue
            r = run_case(n, scheme=scheme, threads=threads)
            results[n][label] = r
            print(
                f"{n:>3} classes, {label}: {r['wall']:.1f} s wall, {r['cpu']:.1f} s CPU (load {r['load']:.2f}), {r['newton']} Newton "
                f"steps, {r['picard']} corrected steps, {r['krylov']} GMRES iterations, residual {r['residual']:.1e}, "
                f"peak RSS {r['peak']:.0f} MB ({r['baseline']:.0f} MB before the solve)",
                flush=True,
            )
        text = scaling_report(class_counts, results)
        write_text_atomic(RESULTS / "bench_mixture.md", with_provenance_line(text, provenance(__file__)))
        print(f"wrote {RESULTS / 'bench_mixture.md'} ({n} classes done)", flush=True)


def main(argv: list[str] | None = None) -> None:
    """The convergence report (unless ``--skip-convergence``) and the cost rows of ``--classes`` (none with
    ``--skip-scaling``); ``--threads``: the thread comparison only; ``--case N SCHEME``: one case (internal)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--classes",
        type=lambda text: tuple(int(n) for n in text.split(",")),
        default=CLASS_COUNTS,
        help=f"class counts of the cost rows, comma-separated (default {','.join(map(str, CLASS_COUNTS))})",
    )
    parser.add_argument("--skip-convergence", action="store_true", help="leave out the convergence report")
    parser.add_argument("--skip-scaling", action="store_true", help="leave out the cost rows")
    parser.add_argument("--threads", action="store_true", help="run only the BLAS thread comparison and print it")
    parser.add_argument("--case", nargs=2, metavar=("N", "SCHEME"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.case is not None:
        n_classes = int(args.case[0])
        print(json.dumps(intruder_case() if n_classes == 0 else steady_case(n_classes, args.case[1])))
        return
    print(machine(), flush=True)
    if args.threads:
        print(thread_report())
        return
    if not args.skip_convergence:
        from provenance import provenance, with_provenance_line

        from popbal.io.atomic import write_text_atomic

        write_text_atomic(RESULTS / "mixture_convergence.md", with_provenance_line(convergence_report(), provenance(__file__)))
        print(f"wrote {RESULTS / 'mixture_convergence.md'}")
    if not args.skip_scaling:
        run_scaling(args.classes)


if __name__ == "__main__":
    main()
