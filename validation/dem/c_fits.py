"""The settings and the report rows shared by the two 'c two ways' studies (``c_two_ways.py``, ``gt2_c_two_ways.py``).

Not a study: the fits themselves are :mod:`popbal.fitting.descending_scan` (histograms)
and :func:`popbal.fitting.velocity_fits.direct_drag_rate` (the direct estimate); this
module holds what the two scripts (and ``gt2_joint_fit.py``'s check solves) must share to
give comparable numbers: the c grid, the kinetic-stress model towards higher or lower K,
the converged solve with its fallback, and the table row of a size.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from popbal.closures import KineticStressSegregation, SegregationModel
from popbal.fields.kinematic import KinematicField
from popbal.fitting.descending_scan import FIELD_GRID_FALLBACK, DescendingScan, SteadyProbabilities

#: Search range of c, 1/s, and points per decade of its scan grid.
C_BOUNDS = (0.3, 3000.0)
PER_DECADE = 20
#: Coarser scan of the reference fit with the opposite sign (towards lower K).
REFERENCE_PER_DECADE = 4
#: Bootstrap units (s) and resamples, as in segregation.py.
UNIT = 10.0
N_BOOT = 200


def geometric_grid(per_decade: int, bounds: tuple[float, float] = C_BOUNDS) -> np.ndarray:
    """The geometric grid (of c, 1/s, by default) over ``bounds`` with ``per_decade`` points per decade (ends included)."""
    return np.geomspace(*bounds, round(per_decade * math.log10(bounds[1] / bounds[0])) + 1)


def converged_probabilities(field: KinematicField, ratio: float, tau: float, towards: str) -> SteadyProbabilities:
    """Converged steady probabilities of the kinetic-stress law at τ (s), falling back to the field's grid where they cannot converge."""
    model = SegregationModel(tau=tau, segregation=KineticStressSegregation(towards))
    return SteadyProbabilities(field, ratio, model, fallback_options=FIELD_GRID_FALLBACK)


def size_scan(field: KinematicField, ratio: float, tau: float, towards: str, grid: np.ndarray) -> DescendingScan:
    """The descending scan of one size on ``grid`` (1/s) with :func:`converged_probabilities`."""
    return DescendingScan(converged_probabilities(field, ratio, tau, towards), grid)


def format_c(value: float, on_bound: bool = False) -> str:
    """c with three significant digits, flagged when it lies on a bound of the search."""
    return f"{value:.3g}" + (" (bound)" if on_bound else "")


def format_interval(interval: list[float] | None) -> str:
    """An interval of c, or the note that it is unbounded."""
    return "unbounded (β interval contains 0)" if interval is None else f"[{interval[0]:.3g}, {interval[1]:.3g}]"


def comparison_rows(record: dict[str, Any]) -> list[dict[str, Any]]:
    """The per-size rows of a c-two-ways record, then the pooled one (size and τ None)."""
    return record["sizes"] + [dict(record["pooled"], size_ratio=None, tau=None)]


def comparison_row(row: dict[str, Any]) -> str:
    """The table cells (size, τ, direct c, histogram c, their ratio, the other sign's c) of one row, unterminated."""
    d, h = row["direct"], row["histogram"]
    reference = row.get("histogram_towards_lower")
    ratio = h["c"] / d["c"] if not h["on_bound"] and d["c"] > 0 else float("nan")
    return (
        f"| {'pooled' if row['size_ratio'] is None else format(row['size_ratio'], 'g')} "
        f"| {'' if row['tau'] is None else format(row['tau'], '.3f')} "
        f"| {format_c(d['c'])} | {format_interval(d['c_interval'])} | {', '.join(f'{c:.3g}' for c in d['c_per_run'])} "
        f"| {format_c(h['c'], h['on_bound'])} | {format_interval(h['interval'])} "
        f"| {', '.join(format_c(p['c'], p['on_bound']) for p in h['per_run'])} "
        f"| {'' if math.isnan(ratio) else format(ratio, '.2f')} "
        f"| {'' if reference is None else format_c(reference['c'], reference['on_bound'])} "
    )
