"""Steady mixtures on adapted grids (:mod:`popbal.mixture.adaptive`): the dilute limit, the exact column, and the
error estimate against a reference on a grid 4× finer.

Run: ``python validation/mixture_adaptive.py`` (7 minutes on 2 cores beside a DEM run at a load of 1–2; the
4-class reference alone takes 2.5). At the paper's c = 22 1/s
and τ = 1 ms, fick, class diffusion:

1. **Dilute limit.** A class of vanishing inventory (s = 4.9 at 1e-6 of the bed, the rest s = 1) in a mixture
   solved by :func:`~popbal.mixture.adaptive.adaptive_steady_mixture`, against the converged intruder
   (:func:`popbal.steady_intruder`, s/s̄ = 4.9) and against the mixture on the field's own grid, on the analytic
   default field (``popbal.default_field()``, 248 × 50) and on the specification model
   (``perpetual_avalanche((248, 50), **SPECIFICATION_PRESSURE)`` with ``KineticStressSegregation("lower")``).
2. **Reference 4× finer.** The adapted answer's grid with every cell split 4 × 4, the kinematics rebuilt from the
   data there (:func:`~popbal.fields.reconstruction.reconstructed_field`), solved by the same mixture solve: the
   "true" error of each class map (widths, L1 of the cell averages on the adapted grid) and of the
   harmonic-mean-size map, against the estimates the adaptive solve attached; for the dilute mixture and a
   bidisperse one (sizes 1 and 2, half each) on both fields, and a 4-class log-normal one (median 1, σ = 0.3)
   on the default field. The reference's own error is about 1/16 of the
   adapted answer's (order 2, spacing ÷ 4).
3. **Gray–Thornton column.** The bidisperse column of ``tests/test_mixture_laws.py`` from 20 cells, against the
   exact logistic profile.
4. **Conservation** of every adapted answer: Σφ = 1, inventories, φ ≥ 0 (the solver's φ, nothing clipped).

Writes ``validation/results/mixture_adaptive.md``; every wall time is listed with the load average when it ended.
``--quick`` runs every step on 62 × 12 fields with a reference 2× finer and prints the report instead (a smoke test
of the script, about a minute).
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # threaded BLAS on shared cores only adds contention

import functools  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from provenance import add_conditions_argument, provenance, with_provenance_line  # noqa: E402

import popbal  # noqa: E402
from popbal.fields.perpetual_avalanche import SPECIFICATION_PRESSURE  # noqa: E402
from popbal.fields.reconstruction import reconstructed_field, subdivide_edges  # noqa: E402
from popbal.fields.remap import remap_density  # noqa: E402
from popbal.io.atomic import write_text_atomic  # noqa: E402
from popbal.mixture import size_classes, steady_mixture  # noqa: E402
from popbal.mixture.accuracy import class_density  # noqa: E402
from popbal.mixture.adaptive import adaptive_steady_mixture  # noqa: E402
from popbal.numerics.accuracy import density_moments  # noqa: E402
from popbal.statistics import l1_distance  # noqa: E402
from popbal.verification import column_field  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from test_mixture_laws import DEPTH, PRESSURE, TAU, UniformShearGravity, gray_thornton  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
ACCURACY = 0.02
DILUTE = ([1.0, 4.9], [1.0 - 1e-6, 1e-6])
QUICK = "--quick" in sys.argv
SHAPE = (62, 12) if QUICK else (248, 50)
REFERENCE_FACTOR = 2 if QUICK else 4
LOWER = popbal.KineticStressSegregation("lower")
#: The mixtures of section 2 beyond the dilute one, and the fields they are solved on (4 classes: the default field only, for time).
MIXTURES = (
    ("bidisperse 1 and 2, 50/50", ([1.0, 2.0], [0.5, 0.5]), ("analytic default", "specification (towards lower)")),
    ("log-normal, 4 classes", (size_classes(lognormal=(1.0, 0.3), n=4), None), ("analytic default",)),
)


@dataclass
class Timed:
    """A result, its wall time (s) and the 1-minute load average when it ended."""

    value: object
    wall: float
    load: float

    def cost(self) -> str:
        return f"{self.wall:.1f} s (load {self.load:.1f})"


def timed(function, *args, **kwargs) -> Timed:
    start = time.perf_counter()
    value = function(*args, **kwargs)
    return Timed(value, time.perf_counter() - start, os.getloadavg()[0])


def fields() -> dict[str, tuple[popbal.KinematicField, dict]]:
    """The two fields, each with the model keywords it is solved with."""
    return {
        "analytic default": (popbal.perpetual_avalanche(SHAPE) if QUICK else popbal.default_field(), {}),
        "specification (towards lower)": (popbal.perpetual_avalanche(SHAPE, **SPECIFICATION_PRESSURE), {"segregation": LOWER}),
    }


def widths_mm(grid: popbal.RectilinearGrid, density: np.ndarray) -> str:
    m = density_moments(grid, density)
    return f"{1e3 * m.std_x:.2f} × {1e3 * m.std_z:.3f}"


def dilute_section(cases) -> tuple[list[str], dict]:
    lines = [
        "## 1. The dilute limit: s = 4.9 at 1e-6 of the bed",
        "",
        "Widths: standard deviations x × z of the class's map φ/∫φ (mm). L1 to the intruder: the two maps averaged",
        "onto the data grid (which both grids subdivide) and compared there. Relative differences are to the intruder.",
        "",
        "| field | solve | grid | widths (mm) | std x vs intruder | std z vs intruder | L1 to intruder | estimated rel. width | estimated L1 | wall |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    adapted = {}
    for name, (field, model) in cases.items():
        solve = functools.partial(steady_mixture, sizes=DILUTE[0], fractions=DILUTE[1], estimate_error=False, resolution="field", **model)
        intruder = timed(popbal.steady_intruder, field, 4.9, **model)
        try:
            on_field = timed(solve, field)
            adaptive = timed(adaptive_steady_mixture, field, solve, accuracy=ACCURACY)
        except popbal.PopbalError as error:  # reported, not hidden
            lines.append(f"| {name} | mixture | – | {type(error).__name__}: {str(error)[:200]} | | | | | | |")
            continue
        adapted[name] = adaptive
        reference = intruder.value.moments(0)
        ie = intruder.value.error_estimate
        lines.append(
            f"| {name} | `steady_intruder` (auto) | {' × '.join(map(str, intruder.value.grids[0].shape))} "
            f"| {1e3 * reference.std_x:.2f} × {1e3 * reference.std_z:.3f} | – | – | – | {ie.relative_width:.1e} | {ie.l1:.1e} | {intruder.cost()} |"
        )
        for label, run in (("mixture on the field's grid", on_field), ("`adaptive_steady_mixture`", adaptive)):
            state = run.value
            grid = state.field.grid
            density = class_density(state, 1)
            m = density_moments(grid, density)
            on_data = remap_density(density, grid.x_edges, grid.z_edges, field.grid.x_edges, field.grid.z_edges)
            distance = l1_distance(field.grid, on_data, intruder.value.density)
            estimate = f"{state.estimates[1].relative_width:.1e} | {state.estimates[1].l1:.1e}" if state.estimates else "– | –"
            lines.append(
                f"| {name} | {label} | {grid.shape[0]} × {grid.shape[1]} | {widths_mm(grid, density)} "
                f"| {m.std_x / reference.std_x - 1:+.2%} | {m.std_z / reference.std_z - 1:+.2%} | {distance:.1e} | {estimate} | {run.cost()} |"
            )
    return lines, adapted


def reference_field(data: popbal.KinematicField, grid: popbal.RectilinearGrid) -> popbal.KinematicField:
    """The data kinematics on ``grid`` with every cell split ``REFERENCE_FACTOR`` × ``REFERENCE_FACTOR``."""
    x = subdivide_edges(grid.x_edges, np.full(grid.shape[0], REFERENCE_FACTOR))[0]
    z = subdivide_edges(grid.z_edges, np.full(grid.shape[1], REFERENCE_FACTOR))[0]
    return reconstructed_field(data, x, z)


def averaged(values: np.ndarray, source: popbal.RectilinearGrid, target: popbal.RectilinearGrid) -> np.ndarray:
    """Cell averages over ``target``'s cells of a map on ``source`` (which subdivides it)."""
    return remap_density(np.where(source.mask, values, 0.0), source.x_edges, source.z_edges, target.x_edges, target.z_edges)


def reference_section(cases, adapted_dilute) -> tuple[list[str], list[float], dict]:
    lines = [
        f"## 2. The estimate against a reference {REFERENCE_FACTOR}× finer",
        "",
        f"Reference: the adapted grid with every cell split {REFERENCE_FACTOR} × {REFERENCE_FACTOR}, solved by the same mixture solve.",
        "True errors: relative width errors |std − std_ref| / std_ref, the larger of x and z; L1 of the class map's cell averages",
        "on the adapted grid against the reference's; the harmonic-mean-size map's L1 relative to its variation. Ratio:",
        "estimated over true (the target: within a factor 3). Classes whose true error is below 1e-4 are listed but their ratios",
        "are left out of the summary (the reference's own error, about 1/16 of the answer's, is then comparable).",
        "",
        "| field | mixture | class (size) | adapted grid | reference grid | true rel. width | estimated | ratio | true L1 | estimated L1 | ratio |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    ratios: list[float] = []
    extra: dict = {}
    map_lines = [
        "",
        "Harmonic-mean-size map:",
        "",
        "| field | mixture | true relative L1 | estimated | ratio | adapted solve | reference solve |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, (field, model) in cases.items():
        mixtures = [("dilute 4.9", DILUTE)] + [(label, problem) for label, problem, names in MIXTURES if name in names]
        for mixture, (sizes, fractions) in mixtures:
            solve = functools.partial(steady_mixture, sizes=sizes, fractions=fractions, estimate_error=False, resolution="field", **model)
            if mixture.startswith("dilute") and name not in adapted_dilute:
                continue  # its adapted solve failed: section 1 says why
            try:
                if mixture.startswith("dilute"):
                    adaptive = adapted_dilute[name]
                else:
                    adaptive = timed(adaptive_steady_mixture, field, solve, accuracy=ACCURACY)
                    extra[f"{mixture}, {name}"] = adaptive
                reference = timed(solve, reference_field(field, adaptive.value.field.grid))
            except popbal.PopbalError as error:  # reported, not hidden: the table says which solve failed and why
                lines.append(f"| {name} | {mixture} | – | – | – | {type(error).__name__}: {str(error)[:200]} | | | | | |")
                continue
            rows, map_row, case_ratios = compared(name, mixture, adaptive, reference)
            lines += rows
            map_lines.append(map_row)
            ratios += case_ratios
    return lines + map_lines, ratios, extra


def compared(name: str, mixture: str, adaptive: Timed, reference: Timed) -> tuple[list[str], str, list[float]]:
    """Table rows of one adapted answer against its reference, the size map's row, and the estimated/true ratios."""
    state, ref_state = adaptive.value, reference.value
    grid, fine = state.field.grid, ref_state.field.grid
    print(f"{name}, {mixture}: adapted {grid.shape} in {adaptive.cost()}, reference {fine.shape} in {reference.cost()}", flush=True)
    rows, ratios = [], []
    for k, size in enumerate(state.sizes):
        ours, ref = class_density(state, k), class_density(ref_state, k)
        m, r = density_moments(grid, ours), density_moments(fine, ref)
        true_width = max(abs(m.std_x / r.std_x - 1.0), abs(m.std_z / r.std_z - 1.0))
        true_l1 = l1_distance(grid, ours, averaged(ref, fine, grid))
        estimate = state.estimates[k]
        width_ratio, l1_ratio = estimate.relative_width / true_width, estimate.l1 / true_l1
        ratios += [width_ratio] if true_width > 1e-4 else []
        ratios += [l1_ratio] if true_l1 > 1e-4 else []
        rows.append(
            f"| {name} | {mixture} | {k} ({size:.3g}) | {grid.shape[0]} × {grid.shape[1]} | {fine.shape[0]} × {fine.shape[1]} "
            f"| {true_width:.1e} | {estimate.relative_width:.1e} | {width_ratio:.2f} | {true_l1:.1e} | {estimate.l1:.1e} | {l1_ratio:.2f} |"
        )
    ours_map = np.where(grid.mask, state.harmonic_mean_size, 0.0)
    ref_map = averaged(ref_state.harmonic_mean_size, fine, grid)
    mean = grid.integrate(ours_map) / grid.integrate(np.ones(grid.shape))
    true_map = grid.integrate(np.abs(ours_map - ref_map)) / grid.integrate(np.abs(ours_map - mean))
    estimated_map = state.info["size_map_estimate"]["relative"]
    ratios += [estimated_map / true_map] if true_map > 1e-4 else []
    map_row = f"| {name} | {mixture} | {true_map:.1e} | {estimated_map:.1e} | {estimated_map / true_map:.2f} | {adaptive.cost()} | {reference.cost()} |"
    return rows, map_row, ratios


def column_section() -> tuple[list[str], Timed]:
    law = UniformShearGravity(B=1.0, tilt=0.0, rate=2e-3)
    model = popbal.SegregationModel(tau=TAU, segregation=law, diffusivity=popbal.KineticStressDiffusivity(size_exponent=0.0))
    column = column_field(lambda z: np.full_like(z, PRESSURE), 20, DEPTH)
    solve = functools.partial(steady_mixture, sizes=[1.0, 2.0], fractions=[0.7, 0.3], model=model, estimate_error=False, resolution="field")
    run = timed(adaptive_steady_mixture, column, solve, accuracy=ACCURACY)
    state = run.value
    grid = state.field.grid
    nodes, weights = np.polynomial.legendre.leggauss(8)
    half = 0.5 * np.diff(grid.z_edges)
    points = grid.z[:, None] + half[:, None] * nodes[None]
    exact = ((gray_thornton(points, law.rate, 0.3) * weights).sum(axis=1) / 2.0)[None, :]
    lines = [
        "## 3. The Gray–Thornton column on an adapted grid",
        "",
        "`tests/test_mixture_laws.py`'s bidisperse column (q = 139 1/m: a front of 1/q = 7 mm) from 20 cells of 5 mm;",
        "class maps against the exact cell means (8-point Gauss–Legendre).",
        "",
        "| class | adapted grid | mean abs. φ error | true rel. width (z) | estimated | true L1 | estimated L1 | ratio | wall |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for k, exact_phi in ((0, 1.0 - exact), (1, exact)):
        exact_density = exact_phi / grid.integrate(exact_phi)
        ours = class_density(state, k)
        true_moments, moments = density_moments(grid, exact_density), density_moments(grid, ours)
        true_l1 = l1_distance(grid, ours, exact_density)
        estimate = state.estimates[k]
        lines.append(
            f"| {k} | 1 × {grid.shape[1]} | {np.mean(np.abs(state.phi[..., k] - exact_phi)):.1e} "
            f"| {abs(moments.std_z / true_moments.std_z - 1):.1e} | {estimate.relative_std_z:.1e} | {true_l1:.1e} | {estimate.l1:.1e} "
            f"| {estimate.l1 / true_l1:.2f} | {run.cost()} |"
        )
    return lines, run


def conservation_section(results: dict[str, Timed]) -> list[str]:
    lines = [
        "## 4. Conservation on the adapted grids",
        "",
        "The solver's own φ (nothing clipped or rescaled).",
        "",
        "| run | grid | max Σφ error | max inventory error | min φ |",
        "|---|---|---|---|---|",
    ]
    for label, run in results.items():
        state = run.value
        grid = state.field.grid
        lines.append(
            f"| {label} | {grid.shape[0]} × {grid.shape[1]} | {state.sum_error:.1e} | {state.inventory_error.max():.1e} | {state.min_fraction:.1e} |"
        )
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_conditions_argument(parser)
    parser.add_argument("--quick", action="store_true", help="62 × 12 fields, a reference 2× finer, the report printed (read as QUICK)")
    conditions = parser.parse_args(argv).conditions
    start_load = os.getloadavg()
    cases = fields()
    dilute_lines, adapted = dilute_section(cases)
    reference_lines, ratios, poly = reference_section(cases, adapted)
    column_lines, column = column_section()
    runs = {f"dilute 4.9, {name}": run for name, run in adapted.items()}
    runs.update(poly)
    runs["Gray–Thornton column"] = column
    within = sum(1 / 3 <= r <= 3 for r in ratios)
    ratios = ratios or [float("nan")]
    lines = [
        "# Steady mixtures on adapted grids",
        "",
        "Measured by `validation/mixture_adaptive.py` with `popbal.mixture.adaptive.adaptive_steady_mixture` at c = 22 1/s,",
        f"τ = 1 ms, accuracy {ACCURACY}, the corrected scheme; {os.cpu_count()} cores{f' ({conditions})' if conditions else ''}, load average",
        f"{start_load[0]:.1f} at the start; each wall time is given with the load when it ended (upper bounds).",
        "",
        *dilute_lines,
        "",
        *reference_lines,
        "",
        *column_lines,
        "",
        *conservation_section(runs),
        "",
        "## Summary",
        "",
        f"- Estimated over true error (widths, L1 and the size map, true errors above 1e-4): {min(ratios):.2f} … {max(ratios):.2f};",
        f"  {within} of {len(ratios)} within a factor 3.",
    ]
    text = with_provenance_line("\n".join(lines) + "\n", provenance(__file__))
    if not QUICK:
        write_text_atomic(RESULTS / "mixture_adaptive.md", text)
    print(text)


if __name__ == "__main__":
    main()
