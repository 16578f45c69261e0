"""Convergence of the local d50 map as a sieve curve is cut into more classes (issue 14, item 4).

Run: ``python validation/mixture_quantiles.py`` (about 4 minutes on 2 shared cores). A
measured-style sieve curve (nine sieves of an R10-like series, passing fractions of a
log-normal with median 1 and σ = 0.3 of ln s) is cut into N = 8, 16, 32, 64 and 128
classes of equal volume (:func:`popbal.mixture.size_classes` with ``sieve=``); each
mixture is solved to its steady state on the default field with the default model.
The local d50 map (:meth:`popbal.mixture.MixtureComposition.size_quantile`) of each
N is compared with the next: the distances ``e_N = ‖d50_N − d50_2N‖`` (area-weighted
mean and maximum over the bed) fall like ``N^−p``, and ``p = log2(e_N / e_2N)`` is the
observed rate. Writes ``validation/results/mixture_quantiles.md`` and
``mixture_quantiles_d50.png`` (the d50 maps and the last difference).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # threaded BLAS on shared cores only adds contention

import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from provenance import provenance, with_provenance_line  # noqa: E402
from scipy.special import ndtr  # noqa: E402

import popbal  # noqa: E402
from popbal.io.atomic import write_text_atomic  # noqa: E402
from popbal.mixture import size_classes, steady_mixture  # noqa: E402
from popbal.mixture.maps import plot_maps  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
CLASS_COUNTS = (8, 16, 32, 64, 128)
SIEVES = np.array([0.4, 0.5, 0.63, 0.8, 1.0, 1.25, 1.6, 2.0, 2.5])
SIGMA = 0.3


def sieve_curve() -> tuple[np.ndarray, np.ndarray]:
    """Sieve sizes and passing fractions (0 at the finest sieve, 1 at the coarsest)."""
    passing = ndtr(np.log(SIEVES) / SIGMA)
    return SIEVES, (passing - passing[0]) / (passing[-1] - passing[0])


def main() -> None:
    field = popbal.default_field()
    grid = field.grid
    area = grid.cell_area[field.mask]
    curve = sieve_curve()
    maps, rows = {}, []
    load = os.getloadavg()
    for n in CLASS_COUNTS:
        start = time.perf_counter()
        state = steady_mixture(field, size_classes(sieve=curve, n=n), resolution="field")
        wall = time.perf_counter() - start
        maps[n] = state.size_quantile(0.5)
        rows.append((n, wall, state.iterations, state.residual, float(np.nanmin(maps[n])), float(np.nanmax(maps[n]))))
        print(f"{n:>3} classes: {wall:.1f} s, {state.iterations} Newton steps, d50 {rows[-1][4]:.4f} … {rows[-1][5]:.4f}")
    differences = []
    for coarse, fine in zip(CLASS_COUNTS[:-1], CLASS_COUNTS[1:]):
        gap = np.abs(maps[coarse] - maps[fine])[field.mask]
        differences.append((coarse, fine, float(gap @ area / area.sum()), float(gap.max())))
    mean_rates = [np.log2(a[2] / b[2]) for a, b in zip(differences[:-1], differences[1:])]
    max_rates = [np.log2(a[3] / b[3]) for a, b in zip(differences[:-1], differences[1:])]
    figure = plot_maps(
        RESULTS / "mixture_quantiles_d50.png",
        grid,
        [maps[n] for n in CLASS_COUNTS[::2]] + [maps[CLASS_COUNTS[-2]] - maps[CLASS_COUNTS[-1]]],
        [f"d50, {n} classes" for n in CLASS_COUNTS[::2]] + [f"d50({CLASS_COUNTS[-2]}) − d50({CLASS_COUNTS[-1]})"],
        ["$d_{50}$"] * len(CLASS_COUNTS[::2]) + [r"$\Delta d_{50}$"],
        columns=2,
    )
    lines = [
        "# Local d50 maps as the number of classes grows",
        "",
        "Measured by `validation/mixture_quantiles.py` on the default 248 × 50 field, default model (fick, harmonic",
        f"scaling, `DEFAULT_SEGREGATION`, c = 22 1/s, τ = 1 ms), on {os.cpu_count()} shared cores (load average "
        f"{load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} at the start).",
        f"Sieve curve: sizes {', '.join(f'{s:g}' for s in SIEVES)}; passing fractions of a log-normal (median 1, σ = {SIGMA})",
        "renormalised to run from 0 to 1, read linearly in ln s between sieves and cut into N classes of equal volume.",
        "",
        "| classes | wall (s) | Newton steps | residual | d50 min | d50 max |",
        "|---|---|---|---|---|---|",
    ]
    lines += [f"| {n} | {w:.1f} | {it} | {res:.1e} | {lo:.4f} | {hi:.4f} |" for n, w, it, res, lo, hi in rows]
    lines += [
        "",
        "Distance between successive d50 maps (area-weighted mean and maximum of abs(Δd50) over the bed, in the",
        "unit of the sizes; the median size is 1):",
        "",
        "| N → 2N | mean of abs(Δd50) | max of abs(Δd50) | observed rate (mean) | observed rate (max) |",
        "|---|---|---|---|---|",
    ]
    for i, (coarse, fine, mean, worst) in enumerate(differences):
        rate_mean = f"{mean_rates[i - 1]:.2f}" if i > 0 else ""
        rate_max = f"{max_rates[i - 1]:.2f}" if i > 0 else ""
        lines.append(f"| {coarse} → {fine} | {mean:.2e} | {worst:.2e} | {rate_mean} | {rate_max} |")
    p = float(np.mean(mean_rates[-2:]))
    last = differences[-1]
    lines += [
        "",
        f"The d50 map converges like N^−{p:.2f} (mean of the last two observed rates of the mean distance). With that",
        f"rate, the error of the {last[1]}-class map is about {last[2] / (2**p - 1):.1e} (mean) by Richardson",
        f"extrapolation, and {last[3] / (2**p - 1):.1e} at worst. Figure: `{figure.name}`.",
    ]
    write_text_atomic(RESULTS / "mixture_quantiles.md", with_provenance_line("\n".join(lines) + "\n", provenance(__file__)))
    print(f"wrote {RESULTS / 'mixture_quantiles.md'} and {figure}")


if __name__ == "__main__":
    main()
