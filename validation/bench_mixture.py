"""Benchmark and accuracy study of the mixture solver (issue 4).

Run: ``python validation/bench_mixture.py`` (about 3 minutes on 2 cores). Writes

* ``validation/results/mixture_convergence.md``: the 1D column against its exact
  zero-flux states (bidisperse and tridisperse, both diffusion options), with the
  observed orders, and the intruder limit against :func:`popbal.steady_intruder`;
* ``validation/results/bench_mixture.md``: wall time, Newton and GMRES iterations
  and peak memory of steady states with 2, 4, 8, 16 and 32 log-normal classes
  (median 1, σ = 0.3 of ln s) on the default 248 × 50 field, from a well-mixed
  start, each in a fresh process, and the growth exponent of the cost with N.

OpenBLAS is limited to one thread (unless ``OPENBLAS_NUM_THREADS`` is set): on
shared cores its threads turn every short dot product into a wait.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import multiprocessing  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
sys.path.insert(0, str(HERE.parent / "tests"))

CLASS_COUNTS = (2, 4, 8, 16, 32)
TARGET_SECONDS = 30.0  # for 16 classes
COLUMN_CELLS = (10, 20, 40, 80, 160)
COLUMN_CASES = (("bidisperse", (1.0, 2.0), (0.5, 0.5)), ("tridisperse", (1.0, 1.5, 2.5), (0.3, 0.4, 0.3)))
COLUMN_C, COLUMN_TAU, COLUMN_DEPTH = 22.0, 0.02, 0.1
INTRUDER_RATIOS = (0.5, 2.0, 3.4)


def peak_rss_mb() -> float:
    """Peak resident set size of this process, MB (``VmHWM``)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return float(line.split()[1]) / 1024
    raise RuntimeError("no VmHWM in /proc/self/status")


def baseline() -> float:
    """Peak RSS after the imports and loading the field, MB."""
    import popbal

    popbal.default_field()
    return peak_rss_mb()


def steady_case(n_classes: int) -> dict[str, float]:
    """One steady state with ``n_classes`` log-normal classes on the default field, in this process."""
    import popbal
    from popbal.mixture import size_classes, steady_mixture

    field = popbal.default_field()
    start = time.perf_counter()
    state = steady_mixture(field, size_classes(lognormal=(1.0, 0.3), n=n_classes))
    wall = time.perf_counter() - start
    return {
        "wall": wall,
        "newton": state.iterations,
        "krylov": state.info["krylov_iterations"],
        "factorisations": state.info["factorisations"],
        "rejected": state.info["rejected_steps"],
        "residual": state.residual,
        "inventory": float(state.inventory_error.max()),
        "sum": state.sum_error,
        "min": state.min_fraction,
        "peak": peak_rss_mb(),
    }


def falling_pressure(z: np.ndarray) -> np.ndarray:
    """Kinetic pressure of the column, falling with height, m²/s²."""
    return 5e-3 * np.exp(-z / 0.04)


def convergence_report() -> str:
    """Markdown tables of the column errors and orders and of the intruder-limit distances."""
    from analytic import column_field, observed_order

    from popbal import perpetual_avalanche, steady_intruder
    from popbal.mixture import steady_mixture
    from popbal.mixture.column import exact_column_fractions, exact_column_inventories
    from popbal.statistics import l1_distance

    lines = [
        "# Mixture solver: exact column states and the intruder limit",
        "",
        "Measured by `validation/bench_mixture.py`.",
        "",
        f"## 1D column at rest, `p = 5e-3 exp(−z/0.04)` m²/s², H = {COLUMN_DEPTH} m, c = {COLUMN_C} 1/s, "
        f"τ = {COLUMN_TAU} s",
        "",
        "Exact zero-flux states (`popbal.mixture.column`) with the fractions given at mid-height; the discrete",
        "steady state has the exact inventories. Error: mean |φ − φ_exact| over cells and classes.",
        "",
        "| mixture | diffusion | "
        + " | ".join(f"{n} cells" for n in COLUMN_CELLS)
        + " | observed order | max Σφ error |",
        "|---|---|" + "---|" * len(COLUMN_CELLS) + "---|---|",
    ]
    for name, sizes, reference in COLUMN_CASES:
        for diffusion in ("class", "common"):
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
                inventories = exact_column_inventories(field.grid.z_edges, *arguments)
                state = steady_mixture(
                    field, sizes, inventories / COLUMN_DEPTH, c=COLUMN_C, tau=COLUMN_TAU, diffusion=diffusion
                )
                errors.append(float(np.mean(np.abs(state.phi[0] - exact_column_fractions(field.z, *arguments)))))
                sums.append(state.sum_error)
            order = observed_order(1.0 / np.array(COLUMN_CELLS), np.array(errors))
            print(f"column {name:<11} {diffusion:<6}: errors {np.array(errors)}, order {order:.3f}")
            lines.append(
                f"| {name} {sizes} | {diffusion} | "
                + " | ".join(f"{e:.3e}" for e in errors)
                + f" | {order:.3f} | {max(sums):.1e} |"
            )
    field = perpetual_avalanche((62, 12))
    lines += [
        "",
        "## Intruder limit on the 62 × 12 perpetual avalanche",
        "",
        "A class of size s with inventory 1e-6 in a bed of size 1 (class diffusion), normalised, against",
        "`steady_intruder(field, s)`: relative L1 distance (the issue's tolerance is 1e-3).",
        "",
        "| s/s̄ | relative L1 distance |",
        "|---|---|",
    ]
    for ratio in INTRUDER_RATIOS:
        state = steady_mixture(field, [1.0, ratio], [1.0 - 1e-6, 1e-6])
        density = state.select(1) / field.grid.integrate(state.select(1))
        distance = l1_distance(field.grid, density, steady_intruder(field, ratio).density)
        print(f"intruder limit s/s̄ = {ratio}: relative L1 distance {distance:.2e}")
        lines.append(f"| {ratio} | {distance:.2e} |")
    return "\n".join(lines) + "\n"


def scaling_report() -> str:
    """Markdown table of the steady-state cost per number of classes, each case in a fresh process."""
    context = multiprocessing.get_context("spawn")
    with context.Pool(1) as pool:
        base = pool.apply(baseline)
    load = os.getloadavg()[0]
    lines = [
        "# Mixture steady state: cost against the number of classes",
        "",
        f"Measured by `validation/bench_mixture.py` on {os.cpu_count()} cores (load average {load:.2f} at the start;",
        "the cores are shared), OpenBLAS threads: " + os.environ["OPENBLAS_NUM_THREADS"] + ".",
        "Default field 248 × 50 (12 400 cells), log-normal classes (median 1, σ = 0.3 of ln s, truncated at ±3σ),",
        "well-mixed start, pseudo-transient Newton with GMRES and the class-block LU preconditioner.",
        f"Peak RSS is that of a fresh process; {base:.0f} MB of it is the interpreter, the imports and the field.",
        "",
        "| classes | unknowns | wall (s) | Newton steps | GMRES iterations | factorisations | rejected | residual "
        "| max inventory error | max Σφ error | min φ | peak RSS (MB) | above baseline (MB) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    walls = []
    for n in CLASS_COUNTS:
        with context.Pool(1) as pool:
            r = pool.apply(steady_case, (n,))
        walls.append(r["wall"])
        print(
            f"{n:>2} classes: {r['wall']:.1f} s, {r['newton']} Newton steps, {r['krylov']} GMRES iterations, "
            f"residual {r['residual']:.1e}, inventory {r['inventory']:.1e}, Σφ {r['sum']:.1e}, min φ {r['min']:.1e}, "
            f"peak RSS {r['peak']:.0f} MB"
        )
        lines.append(
            f"| {n} | {n * 12400} | {r['wall']:.1f} | {r['newton']} | {r['krylov']} | {r['factorisations']} "
            f"| {r['rejected']} "
            f"| {r['residual']:.1e} | {r['inventory']:.1e} | {r['sum']:.1e} | {r['min']:.1e} | {r['peak']:.0f} "
            f"| {r['peak'] - base:.0f} |"
        )
    counts = np.array(CLASS_COUNTS, dtype=float)
    exponent = float(np.polyfit(np.log(counts), np.log(walls), 1)[0])
    upper = float(np.polyfit(np.log(counts[2:]), np.log(walls[2:]), 1)[0])
    sixteen = walls[CLASS_COUNTS.index(16)]
    print(f"growth exponent of wall time with N: {exponent:.2f} (2–32), {upper:.2f} (8–32); 16 classes {sixteen:.1f} s")
    lines += [
        "",
        f"Wall time grows like N^{exponent:.2f} over 2–32 classes (N^{upper:.2f} over 8–32). The linear algebra is",
        "per class: each factorisation of the preconditioner is one sparse LU per class, and the numbers of",
        "Newton steps, GMRES iterations and factorisations hardly change with N; the coupling of the classes",
        "is applied matrix-free through two scalars per face, so the operation counts are linear in N. The excess",
        "over linear was not profiled in detail; the arrays of N × faces values (Jacobian product, Krylov basis)",
        "outgrow the caches as N grows. "
        f"16 classes: {sixteen:.1f} s (target ≤ {TARGET_SECONDS:.0f} s).",
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    from popbal.io.atomic import write_text_atomic

    write_text_atomic(RESULTS / "mixture_convergence.md", convergence_report())
    print(f"wrote {RESULTS / 'mixture_convergence.md'}")
    write_text_atomic(RESULTS / "bench_mixture.md", scaling_report())
    print(f"wrote {RESULTS / 'bench_mixture.md'}")


if __name__ == "__main__":
    main()
