"""The adaptive steady solver never hangs: every legal request answers or refuses within seconds (issue 21, part 5).

Each case is bounded at 30 s of wall time (the aim is 10 s on two idle cores; the bound leaves room for a
loaded machine) and checked for its physical content: a limit the physics sets is returned as that limit
and named, a width no affordable grid resolves is refused with where the density concentrates and why.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

import popbal
from popbal import KinematicField, RectilinearGrid
from popbal.solvers.adaptive import AccuracyNotReached

#: Wall-time bound of one case, s.
BOUND = 30.0


def timed(call, *args, **kwargs):
    start = time.perf_counter()
    result = call(*args, **kwargs)
    return result, time.perf_counter() - start


def linear_pressure_column(n: int = 40, depth: float = 0.1) -> KinematicField:
    """1D column at rest with ``K = p I``, ``p = 1e-3 (1 + 100 z)`` m²/s²: the drift presses large grains onto the top."""
    grid = RectilinearGrid(np.array([0.0, 0.01]), np.linspace(0.0, depth, n + 1))
    p = (1e-3 * (1.0 + 100.0 * grid.z))[None, :]
    return KinematicField.from_stream_function(grid, np.zeros((2, n + 1)), p, np.zeros_like(p), p)


def test_huge_size_ratio_returns_the_s_to_infinity_limit():
    field = popbal.perpetual_avalanche((20, 8))
    result, elapsed = timed(popbal.steady_intruder, field, 1e6)
    assert elapsed < BOUND
    assert result.limit[0] is not None and result.limit[0].startswith("point")
    assert "(x, z) = (" in result.limit[0]
    reference = popbal.steady_intruder(field, 1e6, resolution="field", scheme="exponential_fitting")
    ours, theirs = result.moments(0), reference.moments(0)
    # the field grid's first-order limit is spread over its numerical width (std 0.13 × 0.023 m on 20 × 8 cells):
    # the same point within that spread; ours is the sharper, within its estimate of the densest cell's centre
    assert abs(ours.centroid_x - theirs.centroid_x) <= theirs.std_x + result.error_estimate.centroid_x
    assert abs(ours.centroid_z - theirs.centroid_z) <= theirs.std_z + result.error_estimate.centroid_z
    assert ours.std_x < theirs.std_x and ours.std_z < theirs.std_z
    assert float(result.total_probability()[0]) == pytest.approx(1.0, abs=1e-12)


def test_tiny_size_ratio_answers():
    result, elapsed = timed(popbal.steady_intruder, popbal.perpetual_avalanche((20, 8)), 1e-6)
    assert elapsed < BOUND
    assert result.limit == [None] and result.error_estimate.relative_width <= 0.02
    assert result.moments(0).centroid_z < 2e-3  # small grains on the belt


def test_tiny_tau_returns_the_small_noise_limit():
    result, elapsed = timed(popbal.steady_intruder, popbal.default_field(), 4.9, tau=1e-12)
    assert elapsed < BOUND
    limit = result.limit[0]
    assert limit is not None and limit.startswith("point") and "τ = 1e-12 s" in limit
    # the limit sits on the attractor of the default model (converged centroid 0.352, 0.0439 m at τ = 1 ms)
    moments = result.moments(0)
    assert moments.centroid_z == pytest.approx(0.0439, abs=0.003)


def test_a_layer_pressed_onto_a_wall_is_returned_as_a_wall_layer():
    field = linear_pressure_column()
    result, elapsed = timed(popbal.steady_intruder, field, 4.9, tau=1e-6)
    assert elapsed < BOUND
    limit = result.limit[0]
    assert limit is not None and limit.startswith("wall layer") and "top wall" in limit
    # the exact state P ∝ p^n, n = 2(1 − f)/(c f τ), lies in the top 1e-5 m; the returned one in the top cell
    assert result.moments(0).centroid_z > 0.1 - field.grid.dz[-1]


def test_large_grains_towards_lower_stress_answer_or_refuse_quickly():
    field = popbal.default_field()
    start = time.perf_counter()
    try:
        result = popbal.steady_intruder(field, 4.9, segregation=popbal.KineticStressSegregation("lower"))
    except AccuracyNotReached as error:
        message = str(error)
        assert "accuracy 0.02 asked" in message and "reachable" in message and "GB" in message
        assert "(x, z) = (" in message
    else:
        assert result.limit[0] is not None or result.error_estimate.relative_width <= 0.02
    assert time.perf_counter() - start < BOUND


def test_coarse_data_grid_answers_or_refuses_quickly():
    start = time.perf_counter()
    try:
        result = popbal.steady_intruder(popbal.perpetual_avalanche((8, 4)), 4.9)
    except AccuracyNotReached as error:
        assert "accuracy 0.02 asked" in str(error) and "reachable" in str(error)
    else:
        assert result.error_estimate.relative_width <= 0.02
    assert time.perf_counter() - start < BOUND


def test_dem_field_refuses_from_the_pilot_with_where_and_why():
    field = popbal.load_field("grids/dem_perpetual_avalanche_124x33.vtu")
    start = time.perf_counter()
    with pytest.raises(AccuracyNotReached) as info:
        popbal.steady_intruder(field, [4.9, 1.2])
    assert time.perf_counter() - start < BOUND
    message = str(info.value)
    assert "s/s̄ = 4.9" in message and "accuracy 0.02 asked" in message and "reachable" in message and "GB" in message
    assert "concentrates at (x, z) = (" in message and "D = f τ tr K/2" in message and "τ = 0.001 s" in message
    assert "larger τ" in message and "c ≈ 6 1/s" in message


def test_ordinary_default_case_is_resolved_and_not_a_limit():
    result = popbal.steady_intruder(popbal.default_field(), 4.9)
    assert result.limit == [None]
    moments = result.moments(0)
    # the converged widths of README (std 51.04 × 5.57 mm)
    assert moments.std_x == pytest.approx(0.05104, rel=2e-3) and moments.std_z == pytest.approx(0.005575, rel=2e-3)


@pytest.mark.parametrize(
    ("shape", "sizes"),
    [((8, 4), [1.0, 2.0]), ((31, 6), [1.0, 1e3]), ((31, 6), [1e-3, 1.0])],
    ids=["8x4 data grid", "size ratio 1e3", "size ratio 1e-3"],
)
def test_the_mixture_default_answers_or_refuses_quickly(shape, sizes):
    """``steady_mixture``'s default refines the field's grid: it answers within the accuracy, conserving exactly, or
    refuses naming the accuracy asked and the one reachable."""
    from popbal.mixture import steady_mixture

    start = time.perf_counter()
    try:
        state = steady_mixture(popbal.perpetual_avalanche(shape), sizes, [0.5, 0.5])
    except AccuracyNotReached as error:
        assert "accuracy 0.02 asked" in str(error) and "reachable" in str(error)
    else:
        assert state.info["size_map_estimate"]["relative"] <= 0.02
        assert state.sum_error < 1e-12 and state.inventory_error.max() < 1e-12 and state.min_fraction >= 0
    assert time.perf_counter() - start < BOUND
