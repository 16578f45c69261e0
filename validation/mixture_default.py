"""The mixture default (``resolution="auto"``): when it keeps the field's grid, when it refines, and how right it is.

Run: ``python validation/mixture_default.py`` (about 2 minutes on 2 shared cores). At the paper's c = 22 1/s and
τ = 1 ms, fick, class diffusion, on the two fields of ``validation/mixture_adaptive.py`` (the analytic default,
248 × 50, and the specification model with large grains towards lower K), ``steady_mixture(field, sizes, fractions)``
with nothing else asked:

1. **Dilute limit**, where the truth is known: a class of s = 4.9 at 1e-6 of the bed is the converged intruder
   (:func:`popbal.steady_intruder`, s/s̄ = 4.9, which an independent marker reference confirms). The class map's
   widths and L1 distance to it, beside the same solve held to the field's grid (``resolution="field"``), show
   whether the default's decision (keep the field's grid, or refine) was right: kept, the true width error must be
   within the accuracy; refined, the field's grid must have missed it.
2. **Mixtures** without a known answer (bidisperse 1 and 2, half each, on both fields; 4 log-normal classes,
   σ = 0.3, on the default field): the grids the default solved and its estimates
   (``validation/results/mixture_adaptive.md`` measures such estimates against references 4× finer).

Writes ``validation/results/mixture_default.md``, each wall time with the 1-minute load average when it ended (the
solvers' numba kernels are compiled on a small field first, so no wall time includes compilation).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from mixture_adaptive import ACCURACY, DILUTE, MIXTURES, fields, timed, widths_mm
from provenance import add_conditions_argument, provenance, with_provenance_line

import popbal
from popbal.fields.remap import remap_density
from popbal.io.atomic import write_text_atomic
from popbal.mixture import steady_mixture
from popbal.mixture.accuracy import class_density
from popbal.numerics.accuracy import density_moments
from popbal.numerics.grid_design import badness
from popbal.statistics import l1_distance

RESULTS = Path(__file__).resolve().parent / "results"


def solves(state: popbal.MixtureState) -> str:
    """The grids the call solved, in order (``info["levels"]``; the field-grid solve alone has none)."""
    levels = state.info.get("levels") or [{"level": "field", "shape": list(state.field.shape)}]
    return ", ".join(f"{level['level']} {level['shape'][0]} × {level['shape'][1]}" for level in levels)


def worst_estimate(state: popbal.MixtureState) -> float:
    """The largest estimated error the accuracy bounds: class widths, centroids over widths, the mean-size map."""
    grid = state.field.grid
    classes = [badness(e, density_moments(grid, class_density(state, k))) for k, e in enumerate(state.estimates)]
    return max(classes + [state.info["size_map_error"]["harmonic_mean_size"]["grid"]["relative"]])


def dilute_section(cases) -> tuple[list[str], list[str]]:
    lines = [
        "## 1. The dilute limit: s = 4.9 at 1e-6 of the bed, against the converged intruder",
        "",
        "Widths: standard deviations x × z of the class map φ/∫φ (mm). L1 to the intruder: both maps averaged onto the",
        "data grid and compared there. Largest estimate: the largest of the estimated class width errors, centroid errors",
        f"over widths and the mean-size map's relative error (what `accuracy` = {ACCURACY} bounds).",
        "",
        "| field | call | grids solved | widths (mm) | std x vs intruder | std z vs intruder | L1 to intruder | largest estimate | wall |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    verdicts = []
    for name, (field, model) in cases.items():
        intruder = timed(popbal.steady_intruder, field, 4.9, **model)
        reference = intruder.value.moments(0)
        lines.append(
            f"| {name} | `steady_intruder(field, 4.9)` | {' × '.join(map(str, intruder.value.grids[0].shape))} "
            f"| {1e3 * reference.std_x:.2f} × {1e3 * reference.std_z:.3f} | – | – | – "
            f"| {intruder.value.error_estimate.relative_width:.1e} | {intruder.cost()} |"
        )
        true_errors = {}
        for label, options in (("default", {}), ('`resolution="field"`', {"resolution": "field"})):
            run = timed(steady_mixture, field, *DILUTE, **model, **options)
            state = run.value
            grid = state.field.grid
            density = class_density(state, 1)
            m = density_moments(grid, density)
            on_data = remap_density(density, grid.x_edges, grid.z_edges, field.grid.x_edges, field.grid.z_edges)
            dx, dz = m.std_x / reference.std_x - 1, m.std_z / reference.std_z - 1
            true_errors[label] = (max(abs(dx), abs(dz)), state)
            lines.append(
                f"| {name} | {label} | {solves(state)} | {widths_mm(grid, density)} | {dx:+.2%} | {dz:+.2%} "
                f"| {l1_distance(field.grid, on_data, intruder.value.density):.1e} | {worst_estimate(state):.1e} | {run.cost()} |"
            )
        error, state = true_errors["default"]
        field_error, on_field = true_errors['`resolution="field"`']
        if len(state.info["levels"]) == 1:
            verdict = f"kept the field's grid, and its true width error is {error:.2%}: " + (
                "within the accuracy" if error <= ACCURACY else "beyond the accuracy (a wrong acceptance)"
            )
        else:
            verdict = f"refined to a true width error of {error:.2%}; the field's grid was {field_error:.2%} off " + (
                "(refining was needed)"
                if field_error > ACCURACY
                else f"(within the accuracy: its estimate {worst_estimate(on_field):.1e} was conservative)"
            )
        verdicts.append(f"- {name}: the default {verdict}.")
    return lines, verdicts


def mixtures_section(cases) -> list[str]:
    lines = [
        "## 2. Mixtures: what the default solved",
        "",
        "| field | mixture | grids solved | largest estimate | max Σφ error | max inventory error | min φ | wall |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, (sizes, fractions), names in MIXTURES:
        for name in names:
            field, model = cases[name]
            run = timed(steady_mixture, field, sizes, fractions, **model)
            state = run.value
            lines.append(
                f"| {name} | {label} | {solves(state)} | {worst_estimate(state):.1e} | {state.sum_error:.1e} "
                f"| {state.inventory_error.max():.1e} | {state.min_fraction:.1e} | {run.cost()} |"
            )
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_conditions_argument(parser)
    conditions = parser.parse_args(argv).conditions
    start_load = os.getloadavg()
    # compile the solvers' numba kernels (a fresh checkout has no cache) before anything is timed
    small = popbal.perpetual_avalanche((31, 6))
    popbal.steady_intruder(small, DILUTE[0][1])
    steady_mixture(small, *DILUTE, resolution="field")
    cases = fields()
    dilute_lines, verdicts = dilute_section(cases)
    lines = [
        "# The mixture default: the field's grid where it meets the accuracy, refined where not",
        "",
        "Measured by `validation/mixture_default.py`: `steady_mixture(field, sizes, fractions)` with nothing else asked",
        f'(`resolution="auto"`, accuracy {ACCURACY}, the corrected scheme) at c = 22 1/s, τ = 1 ms; {os.cpu_count()} cores'
        f"{f' ({conditions})' if conditions else ''}, load average {start_load[0]:.1f} at the start.",
        "",
        *dilute_lines,
        "",
        *verdicts,
        "",
        *mixtures_section(cases),
    ]
    text = with_provenance_line("\n".join(lines) + "\n", provenance(__file__))
    write_text_atomic(RESULTS / "mixture_default.md", text)
    print(text)


if __name__ == "__main__":
    main()
