"""Grid convergence of a mixture's class maps at the paper's τ = 1 ms, both schemes, and the error estimates checked.

Run: ``python validation/mixture_accuracy.py`` (about 6 minutes on 2 shared cores). The
analytic perpetual avalanche on a 124 × 25 grid is rebuilt on that grid subdivided
×1, ×2 and ×4 (:func:`popbal.fields.reconstruction.reconstructed_field`, the kinematics
of the same cell on finer grids); an 8-class log-normal mixture (median 1, σ = 0.3) is
solved to its steady state on each, with the default model (c = 22 1/s, τ = 1 ms,
fick, harmonic scaling, ``DEFAULT_SEGREGATION``), by exponential fitting alone and by
the default corrected scheme (:mod:`popbal.mixture.correction`). For every class, its
map ``φ_k / ∫φ_k`` is treated as a density: the L1 distances between successive
resolutions (remapped onto the coarser grid, :func:`popbal.fields.remap.remap_density`)
give the observed order ``p = log2(e_{×1,×2} / e_{×2,×4})``.

The error estimate that ``steady_mixture`` attaches to the ×1 and ×2 results (a second
solve on the grid twice as coarse, :mod:`popbal.mixture.accuracy`) is compared with
the "true" error, the distance to the corrected ×4 map; the reference's own error is
its estimate from the ×2 and ×4 corrected maps (Richardson, order 2), listed with it.
Writes ``validation/results/mixture_accuracy.md``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # threaded BLAS on shared cores only adds contention

import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from provenance import provenance, with_provenance_line  # noqa: E402

import popbal  # noqa: E402
from popbal.fields.reconstruction import reconstructed_field, subdivide_edges  # noqa: E402
from popbal.fields.remap import remap_density  # noqa: E402
from popbal.io.atomic import write_text_atomic  # noqa: E402
from popbal.mixture import size_classes, steady_mixture  # noqa: E402
from popbal.mixture.accuracy import class_density  # noqa: E402
from popbal.numerics.accuracy import density_moments, richardson_estimate  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
BASE_SHAPE = (124, 25)
FACTORS = (1, 2, 4)
N_CLASSES = 8
SCHEMES = ("exponential_fitting", "corrected")


def subdivided(field: popbal.KinematicField, factor: int) -> popbal.KinematicField:
    """``field`` rebuilt on its grid with every cell split into factor × factor cells."""
    grid = field.grid
    x = subdivide_edges(grid.x_edges, np.full(grid.shape[0], factor))[0]
    z = subdivide_edges(grid.z_edges, np.full(grid.shape[1], factor))[0]
    return reconstructed_field(field, x, z)


def distance(fine: popbal.MixtureState, coarse: popbal.MixtureState, k: int) -> float:
    """L1 distance of class k's maps, the finer remapped onto the coarser grid."""
    fg, cg = fine.field.grid, coarse.field.grid
    on_coarse = remap_density(class_density(fine, k), fg.x_edges, fg.z_edges, cg.x_edges, cg.z_edges)
    return float(cg.integrate(np.abs(on_coarse - class_density(coarse, k))))


def relative_width_z(state: popbal.MixtureState, reference: popbal.MixtureState, k: int) -> float:
    """|std_z − std_z(reference)| / std_z(reference) of class k's map."""
    own = density_moments(state.field.grid, class_density(state, k)).std_z
    ref = density_moments(reference.field.grid, class_density(reference, k)).std_z
    return abs(own - ref) / ref


def main() -> None:
    base = popbal.perpetual_avalanche(BASE_SHAPE)
    classes = size_classes(lognormal=(1.0, 0.3), n=N_CLASSES)
    load = os.getloadavg()
    fields = {factor: subdivided(base, factor) for factor in FACTORS}
    states: dict[tuple[str, int], popbal.MixtureState] = {}
    walls: dict[tuple[str, int], float] = {}
    for scheme in SCHEMES:
        for factor in FACTORS:
            start = time.perf_counter()
            # the finest grid is the reference: its own estimate is made from the ×2 and ×4 maps below
            states[scheme, factor] = steady_mixture(
                fields[factor], classes, scheme=scheme, estimate_error=factor < FACTORS[-1], resolution="field"
            )
            walls[scheme, factor] = time.perf_counter() - start
            state = states[scheme, factor]
            print(
                f"{scheme} ×{factor}: {fields[factor].shape}, {walls[scheme, factor]:.1f} s (with its estimate), "
                f"{state.iterations} Newton steps, Picard {state.info.get('picard_steps', '-')}, residual {state.residual:.1e}"
            )
    reference = states["corrected", FACTORS[-1]]
    half = states["corrected", FACTORS[-2]]
    reference_error = [
        richardson_estimate(reference.field.grid, class_density(reference, k), half.field.grid, class_density(half, k), order=2.0)
        for k in range(N_CLASSES)
    ]
    lines = [
        "# Mixture class maps at τ = 1 ms: grid convergence of both schemes, and the error estimates checked",
        "",
        "Measured by `validation/mixture_accuracy.py`: the analytic perpetual avalanche on "
        f"{BASE_SHAPE[0]} × {BASE_SHAPE[1]}, rebuilt on that grid",
        "subdivided ×1, ×2, ×4 (`reconstructed_field`), an 8-class log-normal mixture (median 1, σ = 0.3), default",
        f"model (c = 22 1/s, τ = 1 ms, fick, harmonic scaling, `DEFAULT_SEGREGATION`); {os.cpu_count()} shared cores, load",
        f"average {load[0]:.2f} at the start (wall times are upper bounds).",
        "",
        "| scheme | grid | cells | wall (s), with its estimate | Newton steps | Picard steps | Picard distance | residual | max inventory error | max Σφ error | min φ |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for scheme in SCHEMES:
        for factor in FACTORS:
            state, field = states[scheme, factor], fields[factor]
            picard = state.info.get("picard_error")
            lines.append(
                f"| {scheme} | ×{factor} ({field.shape[0]} × {field.shape[1]}) | {field.grid.mask.sum()} | {walls[scheme, factor]:.1f} "
                f"| {state.iterations} | {state.info.get('picard_steps', '–')} | {'–' if picard is None else f'{picard:.1e}'} "
                f"| {state.residual:.1e} | {state.inventory_error.max():.1e} | {state.sum_error:.1e} | {state.min_fraction:.1e} |"
            )
    lines += [
        "",
        "## Convergence",
        "",
        "Per class k, the map `φ_k / ∫φ_k` as a density; `e(×1,×2)`, `e(×2,×4)`: L1 distance between successive",
        "resolutions on the coarser grid; p: observed order.",
        "",
        "| class | size | EF e(×1,×2) | EF e(×2,×4) | EF p | corrected e(×1,×2) | corrected e(×2,×4) | corrected p |",
        "|---|---|---|---|---|---|---|---|",
    ]
    orders: dict[str, list[float]] = {scheme: [] for scheme in SCHEMES}
    for k, size in enumerate(classes.sizes):
        cells = []
        for scheme in SCHEMES:
            e1 = distance(states[scheme, 2], states[scheme, 1], k)
            e2 = distance(states[scheme, 4], states[scheme, 2], k)
            orders[scheme].append(float(np.log2(e1 / e2)))
            cells += [f"{e1:.2e}", f"{e2:.2e}", f"{orders[scheme][-1]:.2f}"]
        lines.append(f"| {k} | {size:.3f} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Error estimates against the reference",
        "",
        "Reference: the corrected ×4 map, whose own estimated L1 error (Richardson of ×2 and ×4, order 2) is listed.",
        "For the ×1 and ×2 results of each scheme: the L1 error `steady_mixture` estimated (`state.error_estimate`) and",
        "the distance to the reference; and the relative error of the vertical width (std z), estimated and measured.",
        "",
        "| scheme | grid | class | reference's L1 error | estimated L1 | measured L1 | ratio | estimated width z | measured width z |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    ratios: dict[str, list[float]] = {scheme: [] for scheme in SCHEMES}
    for scheme in SCHEMES:
        for factor in FACTORS[:-1]:
            state = states[scheme, factor]
            for k in range(N_CLASSES):
                estimate = state.error_estimate[k]
                measured = distance(reference, state, k)
                ratios[scheme].append(estimate.l1 / measured)
                lines.append(
                    f"| {scheme} | ×{factor} | {k} | {reference_error[k].l1:.1e} | {estimate.l1:.2e} | {measured:.2e} "
                    f"| {estimate.l1 / measured:.2f} | {estimate.relative_std_z:.1e} | {relative_width_z(state, reference, k):.1e} |"
                )
    for scheme in SCHEMES:
        print(f"{scheme}: orders {np.round(orders[scheme], 2)}, estimate/measured {np.round(ratios[scheme], 2)}")
    lines += [
        "",
        "## Summary",
        "",
        f"- Observed orders: exponential fitting {min(orders['exponential_fitting']):.2f} … "
        f"{max(orders['exponential_fitting']):.2f} (median {np.median(orders['exponential_fitting']):.2f}); corrected "
        f"{min(orders['corrected']):.2f} … {max(orders['corrected']):.2f} (median {np.median(orders['corrected']):.2f}).",
        f"- Largest L1 distance of the ×2 (248 × 50) map to the reference: exponential fitting "
        f"{max(distance(reference, states['exponential_fitting', 2], k) for k in range(N_CLASSES)):.3f}, corrected "
        f"{max(distance(reference, states['corrected', 2], k) for k in range(N_CLASSES)):.4f}.",
        f"- Estimated over measured L1 error (×1 and ×2, all classes): exponential fitting "
        f"{min(ratios['exponential_fitting']):.2f} … {max(ratios['exponential_fitting']):.2f}, corrected "
        f"{min(ratios['corrected']):.2f} … {max(ratios['corrected']):.2f} (within a factor of 3 where 1/3 ≤ ratio ≤ 3).",
    ]
    write_text_atomic(RESULTS / "mixture_accuracy.md", with_provenance_line("\n".join(lines) + "\n", provenance(__file__)))
    print(f"wrote {RESULTS / 'mixture_accuracy.md'}")


if __name__ == "__main__":
    main()
