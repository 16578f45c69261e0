"""Cheaper paths of the default mixture call (issue 21, Deliver 4): the class-number solves started from the level above.

Each coarser class level of the size maps' class-number estimate starts from the level above merged in pairs
(:func:`popbal.mixture.class_error.merged_fractions`). Merging is exact bookkeeping: the merged fractions are sums of
two bins', so ``Σ_k φ_k``, the inventories and ``φ ≥ 0`` are kept to round-off (budget 1e-14 absolute: a sum of at
most 64 terms of order 1). The warm-started solves reach the same corrected steady states as the solves from well
mixed, to within their Picard tolerance (the second solves stop at ``10 × 1e-4`` L1 per class density), so the class
part of the estimate agrees to 5 % (measured 0.3 % on the default field with 16 classes), for fewer Newton steps.
"""

from __future__ import annotations

import numpy as np
import pytest

import popbal
from popbal.errors import InputError
from popbal.mixture import size_classes, steady_mixture
from popbal.mixture.accuracy import SIZE_MAPS
from popbal.mixture.class_error import class_number_estimates, merged_classes, merged_fractions
from popbal.mixture.correction import DEFAULT_ITERATION, PICARD_TOLERANCE
from popbal.mixture.steady import DEFAULT_INITIAL_STEP, DEFAULT_TOLERANCE, SECOND_SOLVE_PICARD_FACTOR, _second_solve
from popbal.operator.schemes import solution_scheme

ROUND_OFF = 1e-14
AGREEMENT = 0.05


def test_merged_fractions_are_the_merged_classes_bins() -> None:
    classes = size_classes(lognormal=(1.0, 0.3), n=16)
    rng = np.random.default_rng(3)
    phi = rng.random((5, 4, 16))
    phi /= phi.sum(axis=-1, keepdims=True)
    merged = merged_fractions(phi, classes)
    assert merged.shape == (5, 4, 8)
    assert np.abs(merged.sum(axis=-1) - 1.0).max() < ROUND_OFF
    assert merged.min() >= 0.0
    assert np.allclose(merged[..., 3], phi[..., 6] + phi[..., 7], rtol=0.0, atol=ROUND_OFF)
    # the bed fractions merge as merged_classes merges the bins (its fractions are renormalised: 1e-12 relative)
    assert np.allclose(merged_fractions(classes.fractions, classes), merged_classes(classes).fractions, rtol=1e-12)


def test_merged_fractions_follow_the_sizes_not_the_storage_order() -> None:
    classes = size_classes(lognormal=(1.0, 0.3), n=4)
    shuffled = type(classes)(classes.sizes[::-1].copy(), classes.fractions[::-1].copy(), classes.description, classes.edges)
    phi = np.array([0.4, 0.3, 0.2, 0.1])  # stored largest first: the two smallest are the last two
    assert np.allclose(merged_fractions(phi, shuffled), [0.1 + 0.2, 0.3 + 0.4], rtol=0.0, atol=ROUND_OFF)


def test_merged_fractions_refuse_what_cannot_be_merged() -> None:
    with pytest.raises(InputError, match="cut from a distribution"):
        merged_fractions(np.full(4, 0.25), size_classes([1.0, 2.0, 3.0, 4.0], [0.25] * 4))
    with pytest.raises(InputError, match="one per class"):
        merged_fractions(np.full(6, 1 / 6), size_classes(lognormal=(1.0, 0.3), n=8))


@pytest.fixture(scope="module")
def coarse_member() -> popbal.MixtureState:
    """The 8-class steady state on a small field, solved as the error estimate's members are."""
    field = popbal.perpetual_avalanche((62, 12))
    return steady_mixture(
        field,
        size_classes(lognormal=(1.0, 0.3), n=8),
        estimate_error=False,
        picard_tolerance=SECOND_SOLVE_PICARD_FACTOR * PICARD_TOLERANCE,
        resolution="field",
    )


def test_warm_started_class_levels_agree_with_levels_from_well_mixed_for_fewer_steps(coarse_member) -> None:
    state = coarse_member
    loose = SECOND_SOLVE_PICARD_FACTOR * PICARD_TOLERANCE
    solved: dict[str, list[popbal.MixtureState]] = {"cold": [], "warm": []}

    def cold(classes):
        solved["cold"].append(steady_mixture(state.field, classes, estimate_error=False, picard_tolerance=loose, resolution="field"))
        return solved["cold"][-1]

    def warm(classes, start):
        # the start is the level above merged: its own conservation, then the solve from it
        assert start.shape == (*state.field.grid.shape, len(classes))
        assert np.abs(start.sum(axis=-1) - 1.0)[state.field.mask].max() < ROUND_OFF and start.min() >= 0.0
        # steady_mixture's own class-level solve (the estimate's second solve, from a start)
        options = {"picard_tolerance": PICARD_TOLERANCE, "iteration": DEFAULT_ITERATION}
        options.update(residual_tolerance=DEFAULT_TOLERANCE, initial_step=DEFAULT_INITIAL_STEP)
        solved["warm"].append(_second_solve(state.field, classes, state.params, solution_scheme("corrected"), 100, options, start))
        return solved["warm"][-1]

    cold_parts, _ = class_number_estimates(state, cold)
    warm_parts, cost = class_number_estimates(state, warm, warm_start=True)
    assert cost["classes"] == [4, 2] and cost["start"] == "merged from the level above"
    for quantity in SIZE_MAPS:
        assert warm_parts[quantity].l1 == pytest.approx(cold_parts[quantity].l1, rel=AGREEMENT)
    for level in solved["warm"]:
        assert level.sum_error < 1e-12 and level.inventory_error.max() < 1e-12 and level.min_fraction >= 0.0
    steps = {key: sum(level.iterations for level in levels) for key, levels in solved.items()}
    print(f"\nNewton steps of the class levels: {steps}")
    assert steps["warm"] < steps["cold"]
