"""Transient runs: implicit stepping reaches the steady state; the py-pde path agrees with it."""

from __future__ import annotations

import numpy as np
import pde
import pytest
from analytic import LOWER

from popbal import IntruderPDE, evolve_intruder, perpetual_avalanche, steady_intruder
from popbal.statistics import l1_distance
from popbal.verification import column_field


@pytest.fixture(scope="module")
def small_field():
    return perpetual_avalanche((62, 12))


def test_implicit_run_from_uniform_start_reaches_steady_state(small_field) -> None:
    steady = steady_intruder(small_field, 3.4, resolution="field", scheme="exponential_fitting", estimate_error=False).density
    run = evolve_intruder(small_field, 3.4, t_end=600.0, dt=1.0, n_snapshots=7, scheme="exponential_fitting")
    distances = np.array([l1_distance(small_field.grid, d, steady) for d in run.densities])
    assert distances[0] > 0.5  # the uniform start is far from the attractor
    assert np.all(np.diff(distances[distances > 1e-12]) < 0)
    assert distances[-1] < 1e-10
    assert run.mass_error < 1e-12
    assert run.densities.min() >= 0.0
    np.testing.assert_allclose(run.times, np.arange(0, 601, 100))


def test_explicit_initial_density_is_normalised(small_field, rng: np.random.Generator) -> None:
    initial = rng.random(small_field.shape)
    run = evolve_intruder(small_field, 2.1, t_end=0.1, initial=initial, dt=0.1, n_snapshots=2)
    np.testing.assert_allclose(run.densities[0], initial / small_field.grid.integrate(initial))
    with pytest.raises(ValueError, match="initial density must be non-negative"):
        evolve_intruder(small_field, 2.1, t_end=0.1, initial=-initial)
    with pytest.raises(ValueError, match="unknown initial condition 'gaussian'"):
        evolve_intruder(small_field, 2.1, t_end=0.1, initial="gaussian")
    with pytest.raises(ValueError, match="t_end must be a finite number > 0"):
        evolve_intruder(small_field, 2.1, t_end=0.0)


def test_pypde_numba_rate_matches_numpy_reference(small_field) -> None:
    eq = IntruderPDE(small_field, 3.4, closure="ito")
    state = eq.initial_state()
    state.data += np.linspace(0.0, 1.0, state.data.size).reshape(state.data.shape)
    rhs = eq.make_pde_rhs(state, backend="numba")
    eq.check_rhs_consistency(rhs, state, tol=1e-10)


def test_pypde_path_agrees_with_implicit_path(small_field) -> None:
    """py-pde's explicit Euler at Δt/4 versus backward Euler at Δt and Δt/2.

    Backward Euler is first order, so its error at Δt is about twice the difference
    between the Δt and Δt/2 runs; explicit Euler at Δt/4 errs by about half the Δt/2
    run's error, the other way, so the py-pde result must lie within that estimate
    of the Δt/2 run. (Explicit Euler compiles in about a second; py-pde's adaptive
    Runge–Kutta stepper took 12–25 s to compile.)
    """
    t_end, dt = 10.0, 0.01
    eq = IntruderPDE(small_field, 3.4)
    assert dt / 4 < eq.max_stable_dt  # 0.0025 s against 0.05 s: stable and non-negative
    storage = pde.MemoryStorage()
    final = eq.solve(
        eq.initial_state(),
        t_range=t_end,
        dt=dt / 4,
        solver="euler",
        tracker=[storage.tracker(interrupts=5.0)],
        backend="numba",
    )
    coarse = evolve_intruder(small_field, 3.4, t_end, dt=dt, n_snapshots=2, scheme="exponential_fitting").density
    fine = evolve_intruder(small_field, 3.4, t_end, dt=dt / 2, n_snapshots=2, scheme="exponential_fitting").density
    grid = small_field.grid
    error_estimate = 2.0 * l1_distance(grid, coarse, fine)
    assert l1_distance(grid, fine, final.data) < error_estimate
    assert error_estimate < 1e-2
    assert final.integral == pytest.approx(1.0, abs=1e-10)
    assert len(storage) == 3  # t = 0, 5, 10 stored by py-pde's tracker


def test_pypde_path_needs_uniform_grid() -> None:
    from popbal import KinematicField, RectilinearGrid

    grid = RectilinearGrid(np.array([0.0, 0.01, 0.03]), np.array([0.0, 0.01, 0.02]))
    p = np.full(grid.shape, 1e-3)
    field = KinematicField.from_stream_function(grid, np.zeros((3, 3)), p, 0 * p, p)
    with pytest.raises(ValueError, match="needs a uniform grid"):
        IntruderPDE(field, 2.0)


def test_corrected_transient_conserves_stays_positive_and_reaches_the_corrected_steady_state(small_field) -> None:
    """The capped correction, refreshed as the density moves: the long-time limit is the steady
    state of the corrected scheme on the same grid, and every step conserves to round-off."""
    steady = steady_intruder(small_field, 3.4, resolution="field", scheme="corrected", estimate_error=False).density
    run = evolve_intruder(small_field, 3.4, t_end=3000.0, dt=5.0, n_snapshots=4)
    assert run.info["scheme"] == "corrected" and run.info["factorisations"] > 1 and run.info.factorisations > 1
    assert run.mass_error < 1e-12 and run.densities.min() >= 0.0
    assert l1_distance(small_field.grid, run.density, steady) < 2e-3
    sg = steady_intruder(small_field, 3.4, resolution="field", scheme="exponential_fitting", estimate_error=False).density
    assert l1_distance(small_field.grid, sg, steady) > 0.1  # the two schemes differ: the test can tell them apart


def test_refined_transient_is_remapped_onto_the_field(small_field) -> None:
    run = evolve_intruder(small_field, 2.1, t_end=2.0, dt=0.5, refinement=2, n_snapshots=2)
    assert run.info["solution_shape"] == [124, 24]
    assert run.densities.shape == (2,) + small_field.shape
    assert small_field.grid.integrate(run.density) == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(ValueError, match="refinement must be an integer ≥ 1"):
        evolve_intruder(small_field, 2.1, t_end=1.0, refinement=0)
    with pytest.raises(ValueError, match="unknown scheme 'upwind'"):
        evolve_intruder(small_field, 2.1, t_end=1.0, scheme="upwind")


@pytest.mark.parametrize("scheme", ["corrected", "exponential_fitting"])
def test_transient_error_estimate_bounds_the_column_error_within_a_factor_of_three(scheme: str) -> None:
    """Run to the steady state of a column (t ≫ the diffusion time 200 s), whose exact density is known."""
    c, tau, decay, depth = 22.0, 0.02, 0.04, 0.1
    field = column_field(lambda z: 5e-3 * np.exp(-z / decay), 20, depth)
    run = evolve_intruder(field, 2.0, 3000.0, dt=5.0, c=c, tau=tau, segregation=LOWER, scheme=scheme)
    rate = (1.0 - 0.5) / (c * 0.5 * tau) / decay  # P ∝ exp(rate z), normalised over the 0.01 m wide column
    z = field.grid.z_edges
    exact = np.diff(np.exp(rate * z)) / np.diff(z) / np.expm1(rate * depth) / 0.01  # cell averages
    true = float(np.sum(np.abs(run.density[0] - exact) * field.grid.cell_area[0]))
    estimate = run.error_estimate
    print(f"\n{scheme}: estimated L1 {estimate.l1:.2e}, true {true:.2e}, ratio {estimate.l1 / true:.2f}")
    assert len(run.snapshot_estimates) == len(run.times) - 1 and run.estimates == [estimate]
    assert true / 3 <= estimate.l1 <= 3 * true
