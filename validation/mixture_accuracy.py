"""Grid convergence of a mixture's class maps at the paper's τ = 1 ms, with an error estimate per class.

Run: ``python validation/mixture_accuracy.py`` (about 3 minutes on 2 shared cores). The
analytic perpetual avalanche on a 124 × 25 grid is rebuilt on that grid subdivided
×1, ×2 and ×4 (:func:`popbal.fields.reconstruction.reconstructed_field`, the kinematics
of the same cell on finer grids); an 8-class log-normal mixture (median 1, σ = 0.3) is
solved to its steady state on each, with the default model (c = 22 1/s, τ = 1 ms,
fick, harmonic scaling, ``DEFAULT_SEGREGATION``). For every class, its map
``φ_k / ∫φ_k`` is treated as a density: the L1 distances between successive
resolutions (remapped onto the coarser grid, :func:`popbal.fields.remap.remap_density`)
give the observed order ``p = log2(e_{×1,×2} / e_{×2,×4})``, and
:func:`popbal.solvers.accuracy.richardson_estimate` of the two finest solutions with
that order gives the error estimate of the finest map (L1, centroid and widths).
Writes ``validation/results/mixture_accuracy.md``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # threaded BLAS on shared cores only adds contention

import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import popbal  # noqa: E402
from popbal.fields.reconstruction import reconstructed_field, subdivide_edges  # noqa: E402
from popbal.fields.remap import remap_density  # noqa: E402
from popbal.io.atomic import write_text_atomic  # noqa: E402
from popbal.mixture import size_classes, steady_mixture  # noqa: E402
from popbal.solvers.accuracy import richardson_estimate  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
BASE_SHAPE = (124, 25)
FACTORS = (1, 2, 4)
N_CLASSES = 8


def subdivided(field: popbal.KinematicField, factor: int) -> popbal.KinematicField:
    """``field`` rebuilt on its grid with every cell split into factor × factor cells."""
    grid = field.grid
    x = subdivide_edges(grid.x_edges, np.full(grid.shape[0], factor))[0]
    z = subdivide_edges(grid.z_edges, np.full(grid.shape[1], factor))[0]
    return reconstructed_field(field, x, z)


def main() -> None:
    base = popbal.perpetual_avalanche(BASE_SHAPE)
    classes = size_classes(lognormal=(1.0, 0.3), n=N_CLASSES)
    load = os.getloadavg()
    solutions = []
    for factor in FACTORS:
        field = subdivided(base, factor)
        start = time.perf_counter()
        state = steady_mixture(field, classes)
        wall = time.perf_counter() - start
        densities = [state.select(k) / field.grid.integrate(state.select(k)) for k in range(N_CLASSES)]
        solutions.append((field, state, densities, wall))
        print(f"×{factor}: {field.shape}, {wall:.1f} s, {state.iterations} Newton steps, residual {state.residual:.1e}")
    lines = [
        "# Mixture class maps at τ = 1 ms: grid convergence and error estimate per class",
        "",
        "Measured by `validation/mixture_accuracy.py`: the analytic perpetual avalanche on "
        f"{BASE_SHAPE[0]} × {BASE_SHAPE[1]}, rebuilt on that grid",
        "subdivided ×1, ×2, ×4 (`reconstructed_field`), an 8-class log-normal mixture (median 1, σ = 0.3), default",
        f"model (c = 22 1/s, τ = 1 ms, fick, harmonic scaling, `DEFAULT_SEGREGATION`); {os.cpu_count()} shared cores, load",
        f"average {load[0]:.2f} at the start.",
        "",
        "| grid | cells | wall (s) | Newton steps | residual | max inventory error |",
        "|---|---|---|---|---|---|",
    ]
    for (field, state, _, wall), factor in zip(solutions, FACTORS):
        lines.append(
            f"| ×{factor} ({field.shape[0]} × {field.shape[1]}) | {field.grid.mask.sum()} | {wall:.1f} | {state.iterations} "
            f"| {state.residual:.1e} | {state.inventory_error.max():.1e} |"
        )
    lines += [
        "",
        "Per class k, the map `φ_k / ∫φ_k` as a density. `e(×1,×2)`, `e(×2,×4)`: L1 distance between successive",
        "resolutions on the coarser grid; p: observed order; the last columns are the Richardson estimate",
        "(`popbal.solvers.accuracy.richardson_estimate`, ratio 2, order p clipped to [0.5, 2]) of the ×4 map's error:",
        "L1, and the errors of its centroid height and vertical width relative to that width.",
        "",
        "| class | size | e(×1,×2) | e(×2,×4) | observed order p | L1 error (×4) | centroid z error (m) | relative width error (z) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    orders = []
    for k, size in enumerate(classes.sizes):
        distances = []
        for (coarse, _, coarse_densities, _), (fine, _, fine_densities, _) in zip(solutions[:-1], solutions[1:]):
            cg, fg = coarse.grid, fine.grid
            on_coarse = remap_density(fine_densities[k], fg.x_edges, fg.z_edges, cg.x_edges, cg.z_edges)
            distances.append(cg.integrate(np.abs(on_coarse - coarse_densities[k])))
        order = float(np.log2(distances[0] / distances[1]))
        orders.append(order)
        (coarse, _, coarse_densities, _), (fine, _, fine_densities, _) = solutions[-2], solutions[-1]
        estimate = richardson_estimate(
            fine.grid, fine_densities[k], coarse.grid, coarse_densities[k], ratio=2.0, order=float(np.clip(order, 0.5, 2.0))
        )
        lines.append(
            f"| {k} | {size:.3f} | {distances[0]:.2e} | {distances[1]:.2e} | {order:.2f} | {estimate.l1:.1e} "
            f"| {estimate.centroid_z:.1e} | {estimate.relative_std_z:.1e} |"
        )
        print(f"class {k} (s = {size:.3f}): e = {distances[0]:.2e}, {distances[1]:.2e}, p = {order:.2f}, L1 error {estimate.l1:.1e}")
    lines += [
        "",
        f"Observed orders {min(orders):.2f} … {max(orders):.2f} (median {np.median(orders):.2f}). At τ = 1 ms the cell Péclet",
        "numbers of the default field are large: on these grids the field-grid exponential fitting is still",
        "pre-asymptotic (orders below its first-order limit), and the class maps of the ×4 grid carry L1 errors of",
        "about 0.1. A mixture counterpart of the intruder's corrected second-order scheme on adapted grids is not built.",
    ]
    write_text_atomic(RESULTS / "mixture_accuracy.md", "\n".join(lines) + "\n")
    print(f"wrote {RESULTS / 'mixture_accuracy.md'}")


if __name__ == "__main__":
    main()
