"""The size maps' error from the number of classes: merging bins in pairs is the distribution cut into N/2 bins, and
the class part of the estimate is within a factor of 3 of the true class error on a case whose N-convergence is measured.

The true class error of N classes is the map's L1 distance from the 64-class map on the same grid (log-normal σ = 0.3,
N = 8, 16, 32, on 62 × 12, default model). Round-off budget of the merged classes: 1e-12 relative.
"""

from __future__ import annotations

import numpy as np
import pytest

import popbal
from popbal.errors import InputError
from popbal.mixture import size_classes, steady_mixture
from popbal.mixture.accuracy import SIZE_MAPS, size_map
from popbal.mixture.class_error import coarser_levels, merged_classes

FACTOR = 3.0
LARGEST = 64


@pytest.fixture(scope="module")
def ladder() -> dict[int, popbal.MixtureState]:
    field = popbal.perpetual_avalanche((62, 12))
    return {n: steady_mixture(field, size_classes(lognormal=(1.0, 0.3), n=n), resolution="field") for n in (8, 16, 32, LARGEST)}


@pytest.mark.parametrize("cut", [{"lognormal": (1.0, 0.3)}, {"uniform": (0.5, 2.0)}, {"sieve": ([0.4, 1.0, 2.5], [0.0, 0.6, 1.0])}])
def test_merged_classes_are_the_distribution_cut_into_half_as_many_bins(cut) -> None:
    merged, direct = merged_classes(size_classes(**cut, n=16)), size_classes(**cut, n=8)
    assert np.allclose(merged.sizes, direct.sizes, rtol=1e-12) and np.allclose(merged.fractions, direct.fractions, rtol=1e-12)
    assert np.allclose(merged.edges, direct.edges, rtol=1e-12)


def test_levels_of_the_ladder() -> None:
    assert [len(c) for c in coarser_levels(size_classes(lognormal=(1.0, 0.3), n=8))] == [4, 2]
    assert [len(c) for c in coarser_levels(size_classes(lognormal=(1.0, 0.3), n=6))] == [3]
    assert coarser_levels(size_classes(lognormal=(1.0, 0.3), n=5)) == []
    assert coarser_levels(size_classes([1.0, 2.0, 3.0, 4.0], [0.25] * 4)) == []
    with pytest.raises(InputError, match="bin edges"):
        merged_classes(size_classes([1.0, 2.0, 3.0, 4.0], [0.25] * 4))


@pytest.mark.parametrize("quantity", SIZE_MAPS)
@pytest.mark.parametrize("n", [8, 16, 32])
def test_class_part_is_within_a_factor_of_three_of_the_true_class_error(ladder, quantity, n) -> None:
    state, reference = ladder[n], ladder[LARGEST]
    grid = state.field.grid
    truth_map = size_map(reference, quantity)
    variation = grid.integrate(np.abs(truth_map - grid.integrate(truth_map) / grid.integrate(np.ones(grid.shape))))
    true = grid.integrate(np.abs(size_map(state, quantity) - truth_map)) / variation
    error = state.info["size_map_error"][quantity]
    estimated = error["classes"]["relative"]
    print(f"\n{quantity}, N = {n}: class part {estimated:.2e} ({error['classes']['order_source']}), true {true:.2e}")
    assert 1.0 / FACTOR < estimated / true < FACTOR
    assert error["classes"]["classes"] == [n, n // 2, n // 4]
    total = error["total"]["relative"]
    assert total == pytest.approx(error["grid"]["relative"] + estimated, rel=1e-12)


def test_class_solves_cost_a_fraction_of_the_call(ladder) -> None:
    """The N/2- and N/4-class solves on the pair's coarse grid take less time than the N-class solve itself.

    Measured (CPU time, 2 loaded cores): 0.23 and 0.33 of the solve for 16 and 32 classes on 62 × 12, 0.15 and 0.10 on
    124 × 25; the budget here is 1, loose against the load of a shared machine.
    """
    for state in ladder.values():
        assert state.info["class_solves"]["classes"] == [len(state.sizes) // 2, len(state.sizes) // 4]
        assert state.info["class_solves"]["wall_time"] < state.info["wall_time"]


def test_explicit_classes_say_why_they_have_no_class_part() -> None:
    state = steady_mixture(popbal.perpetual_avalanche((31, 6)), [1.0, 2.0], [0.5, 0.5], tau=0.02, resolution="field")
    error = state.info["size_map_error"]["harmonic_mean_size"]
    assert error["classes"] is None and "explicit classes" in error["classes_note"]
    assert error["total"]["relative"] == pytest.approx(error["grid"]["relative"], rel=1e-12)


def test_adapted_grids_report_the_class_part_beside_the_grid_part() -> None:
    classes = size_classes(lognormal=(1.0, 0.3), n=8)
    state = steady_mixture(popbal.perpetual_avalanche((31, 6)), classes, tau=0.02, resolution="auto")
    error = state.info["size_map_error"]
    assert error["harmonic_mean_size"]["grid"]["relative"] == pytest.approx(state.info["size_map_estimate"]["relative"], rel=1e-12)
    assert error["d50"]["classes"]["classes"] == [8, 4, 2] and error["d50"]["classes"]["relative"] > 0
    assert state.info["class_solves"]["classes"] == [4, 2]
