"""Grids and fields periodic in x: the wrap face in the grid, the operator, the mixture and the markers.

Two fields are used. The *periodic chute* is a shear flow ``ū_x = u₀ z / H`` uniform in x, with
``K = p(z) I``: every column is the same, so a periodic grid of nx columns must give in each column
the one-column solution. The *periodic cell* has ``ψ = ψ₀ S`` and ``p = p₀ (1 + a S)`` with
``S = cos(2π(x/L − s)) sin(πz/H)``: its flow crosses the wrap face (``ū_x ≠ 0`` at x = 0, which no
walled field allows) and runs along the level sets of p, so with kinetic-stress segregation the
exact steady state is ``P ∝ p^n`` (:mod:`popbal.verification.states`), peaked across the wrap.

Round-off budgets: a steady solve on a few hundred cells is exact to ~1e-15 relative; 1e-12
allows the LU factorisation of grids of different shapes a thousand times that. Newton solves of
the mixture stop at their residual tolerance (1e-16 here), not at round-off: 1e-11 bounds the
measured 3.6e-13 between grids of different shapes.
"""

from __future__ import annotations

import numpy as np
import pytest
from analytic import LOWER

import popbal
from popbal import InputError, evolve_intruder, evolve_mixture, lagrangian_intruder, steady_intruder, steady_mixture
from popbal.closures import SegregationModel
from popbal.fields.differences import cell_derivative, face_interpolate, face_normal_derivative
from popbal.fields.grid import RectilinearGrid
from popbal.fields.kinematic import KinematicField
from popbal.fields.reconstruction import reconstructed_field, subdivide_edges
from popbal.io.field_files import load_field, save_field
from popbal.lagrangian import MarkerTables
from popbal.lagrangian.kernels import advance_markers
from popbal.verification import exact_intruder_density, observed_order

L, H = 0.2, 0.1
C, TAU = 22.0, 0.02
MODEL = SegregationModel(c=C, tau=TAU, segregation=LOWER)
#: Relative round-off budget of a direct steady solve (see the module docstring).
ROUND_OFF = 1e-12
SIZES, FRACTIONS = [0.8, 1.25], [0.5, 0.5]
#: Phase of the periodic cell (in periods): p is lowest, and the large intruder's density highest, at x = 0.05 L.
SHIFT = 0.55
#: Bound on binomial z-scores of marker counts: exceeded by one of 20 bins with probability < 1e-6.
Z_BOUND = 5.5


def binomial_z(counts: np.ndarray, probabilities: np.ndarray) -> np.ndarray:
    """z-scores of bin counts against a multinomial with the given bin probabilities."""
    total = counts.sum()
    return (counts - total * probabilities) / np.sqrt(total * probabilities * (1 - probabilities))


def periodic_chute(nx: int, nz: int = 20, u0: float = 0.3) -> KinematicField:
    """Shear flow ``ū_x = u₀ z/H`` (m/s), uniform in x, with ``K = p(z) I`` falling with height."""
    grid = RectilinearGrid.uniform((nx, nz), L, H, periodic_x=True)
    psi = np.tile(u0 * grid.z_edges**2 / (2 * H), (nx + 1, 1))
    p = np.tile(5e-3 * np.exp(-grid.z / 0.04), (nx, 1))
    return KinematicField.from_stream_function(grid, psi, p, np.zeros_like(p), p)


def cell_shape(x: np.ndarray, z: np.ndarray, shift: float) -> np.ndarray:
    return np.outer(np.cos(2 * np.pi * (x / L - shift)), np.sin(np.pi * z / H))


def periodic_cell(shape: tuple[int, int], psi0: float = 3e-4, p0: float = 1e-3, a: float = 0.5, shift: float = SHIFT) -> KinematicField:
    """Cells of flow along the level sets of p that straddle the wrap face (see the module docstring)."""
    grid = RectilinearGrid.uniform(shape, L, H, periodic_x=True)
    p = p0 * (1 + a * cell_shape(grid.x, grid.z, shift))
    return KinematicField.from_stream_function(grid, psi0 * cell_shape(grid.x_edges, grid.z_edges, shift), p, np.zeros_like(p), p)


def rolled(field: KinematicField, k: int) -> KinematicField:
    """The same field shifted by k columns along the period (the data arrays rolled)."""
    psi = np.roll(field.stream_function()[:-1], k, axis=0)
    psi = np.vstack([psi, psi[:1]])
    return KinematicField.from_stream_function(field.grid, psi, *(np.roll(K, k, axis=0) for K in (field.Kxx, field.Kxz, field.Kzz)))


# ---------------------------------------------------------------------------- the grid and the field


def test_the_wrap_face_is_one_open_face_joining_the_end_columns() -> None:
    grid = RectilinearGrid.uniform((4, 3), L, H, periodic_x=True)
    walled = RectilinearGrid.uniform((4, 3), L, H)
    assert grid.faces.n_x == walled.faces.n_x + 3  # one wrap face per row
    assert grid.open_x_faces[0].all() and grid.open_x_faces[-1].all() and not walled.open_x_faces[0].any()
    wrap = grid.faces.x_index[0] == 4
    index = np.arange(12).reshape(4, 3)
    np.testing.assert_array_equal(grid.faces.lower[: grid.faces.n_x][wrap], index[3])
    np.testing.assert_array_equal(grid.faces.upper[: grid.faces.n_x][wrap], index[0])
    assert grid.x_face_spacing[0] == grid.x_face_spacing[-1] == pytest.approx(L / 4, rel=1e-14)
    x_faces, _ = grid.faces.scatter(np.arange(grid.faces.lower.size, dtype=float), grid.shape)
    np.testing.assert_array_equal(x_faces[0], x_faces[-1])  # both copies of the wrap face


def test_a_bed_split_in_x_is_connected_across_the_wrap() -> None:
    mask = np.ones((6, 3), dtype=bool)
    mask[2:4, :] = False  # a gap in the middle: two pieces with walls, one across the wrap
    assert RectilinearGrid.uniform((6, 3), L, H, mask).connected_components() == 2
    periodic = RectilinearGrid.uniform((6, 3), L, H, mask, periodic_x=True)
    assert periodic.connected_components() == 1
    periodic.require_connected()


def test_differences_reach_across_the_wrap() -> None:
    grid = RectilinearGrid.uniform((16, 2), L, H, periodic_x=True)
    k = 2 * np.pi / L
    values = np.tile(np.sin(k * grid.x)[:, None], (1, 2))
    # at x = 0 (the wrap face) the exact derivative is k and the exact value 0
    h = L / 16
    assert face_normal_derivative(values, grid, 0)[0, 0] == pytest.approx(k * np.sin(k * h / 2) / (k * h / 2), rel=1e-12)
    assert abs(face_interpolate(values, grid, 0)[-1, 0]) < 1e-15
    # the central cell derivative in the first and last column uses the neighbour across the wrap
    central = np.sin(k * h) / h * np.cos(k * grid.x)
    np.testing.assert_allclose(cell_derivative(values, grid, 0)[:, 0], central, rtol=0, atol=1e-12 * k)


def test_velocities_that_do_not_close_through_the_wrap_are_refused() -> None:
    grid = RectilinearGrid.uniform((4, 3), L, H, periodic_x=True)
    ux = np.zeros((5, 3))
    ux[1:-1] = 0.1  # a discharge that leaves at x = L through a wall-like row 0 ...
    ux[-1] = 0.1
    with pytest.raises(InputError, match="wrap face differs between its two copies"):
        KinematicField(grid, ux, np.zeros((4, 4)), np.ones((4, 3)), np.zeros((4, 3)), np.ones((4, 3)))
    psi = np.tile(np.linspace(0.0, 1e-3, 4), (5, 1))
    psi[-1, 1:-1] += 1e-4  # ψ at x = L not ψ at x = 0 plus a constant (walls kept streamlines)
    with pytest.raises(InputError, match="what leaves at x = L must re-enter at x = 0"):
        KinematicField.from_stream_function(grid, psi, np.ones((4, 3)), np.zeros((4, 3)), np.ones((4, 3)))


def test_projection_keeps_a_periodic_discharge() -> None:
    x, z = np.linspace(0, L, 17), np.linspace(0, H, 9)
    xc, zc = 0.5 * (x[1:] + x[:-1]), 0.5 * (z[1:] + z[:-1])
    ux = np.outer(1 + 0.3 * np.cos(2 * np.pi * xc / L), np.sin(np.pi * zc / H) ** 2)
    K = np.full(ux.shape, 1e-3)
    field = KinematicField.from_arrays(x, z, ux, np.zeros_like(ux), K, 0 * K, K, periodic_x=True, projection_threshold=np.inf)
    assert field.periodic_x and np.abs(field.velocity_divergence()).max() < 1e-12
    discharge = field.stream_function()[:, -1]  # ψ(top) − ψ(bottom) in every column of corners
    np.testing.assert_allclose(discharge, discharge[0], rtol=1e-12)
    # the mean discharge of the input, ∫ ū_x dz averaged over x, is kept (a periodic potential cannot change it)
    assert discharge[0] == pytest.approx(np.mean(ux.sum(axis=1)) * H / 8, rel=1e-12)


def test_refined_and_stored_fields_stay_periodic(tmp_path) -> None:
    field = periodic_cell((16, 8))
    fine = reconstructed_field(
        field, subdivide_edges(field.grid.x_edges, np.full(16, 3))[0], subdivide_edges(field.grid.z_edges, np.full(8, 2))[0]
    )
    assert fine.periodic_x and fine.shape == (48, 16)
    assert np.abs(fine.velocity_divergence()).max() * (L / 48) / np.abs(fine.ux_face).max() < 1e-12
    np.testing.assert_array_equal(fine.ux_face[0], fine.ux_face[-1])
    # the refined velocity through the wrap approximates the analytic one (ψ₀ π/H cos(2πs) cos(πz/H))
    exact = 3e-4 * np.pi / H * np.cos(2 * np.pi * SHIFT) * np.cos(np.pi * fine.z / H)
    assert np.abs(fine.ux_face[0] - exact).max() < 0.02 * np.abs(exact).max()
    path = save_field(field, tmp_path / "periodic.vtu")
    back = load_field(path)
    assert back.periodic_x and "periodic_x" not in back.metadata
    np.testing.assert_allclose(back.ux_face, field.ux_face, rtol=0, atol=1e-14 * np.abs(field.ux_face).max())


# ---------------------------------------------------------------------------- the intruder


@pytest.mark.parametrize("scheme", ["exponential_fitting", "corrected"])
def test_a_flow_uniform_in_x_gives_the_one_column_solution_in_every_column(scheme: str) -> None:
    options = dict(model=MODEL, resolution="field", scheme=scheme, estimate_error=False)
    many = steady_intruder(periodic_chute(8), 2.0, **options).density
    one = steady_intruder(periodic_chute(1), 2.0, **options).density
    np.testing.assert_allclose(many, np.broadcast_to(one, many.shape), rtol=0, atol=ROUND_OFF * one.max())
    # the same column with walls at its ends and the chute's shear rate passed as measured
    chute = periodic_chute(1)
    walled_grid = RectilinearGrid(chute.grid.x_edges, chute.grid.z_edges)
    K = chute.Kxx
    walled = KinematicField.from_stream_function(walled_grid, np.zeros((2, 21)), K, 0 * K, K, measured_shear_rate=np.full(K.shape, 0.3 / H))
    np.testing.assert_allclose(chute.shear_rate, 0.3 / H, rtol=1e-12)
    np.testing.assert_allclose(steady_intruder(walled, 2.0, **options).density, one, rtol=0, atol=ROUND_OFF * one.max())


def test_the_adaptive_solve_of_a_flow_uniform_in_x_is_uniform_in_x() -> None:
    result = steady_intruder(periodic_chute(8), 2.0, model=MODEL)
    assert all(grid.periodic_x for grid in result.grids)
    density = result.density
    np.testing.assert_allclose(density, np.broadcast_to(density[:1], density.shape), rtol=0, atol=ROUND_OFF * density.max())


def test_a_field_shifted_by_k_columns_gives_the_shifted_density() -> None:
    field = periodic_cell((20, 10))
    shifted = rolled(field, 7)
    options = dict(model=MODEL, resolution="field", scheme="corrected", estimate_error=False)
    density, moved = steady_intruder(field, 2.0, **options).density, steady_intruder(shifted, 2.0, **options).density
    np.testing.assert_allclose(moved, np.roll(density, 7, axis=0), rtol=0, atol=ROUND_OFF * density.max())
    assert np.abs(density - np.roll(density, 7, axis=0)).max() > 0.1 * density.max()  # the shift is visible
    # adapted grids: designed alike up to the Picard iteration's own tolerance (measured 2e-6 of the peak)
    adapted, moved = (steady_intruder(f, 2.0, model=MODEL).density for f in (field, shifted))
    np.testing.assert_allclose(moved, np.roll(adapted, 7, axis=0), rtol=0, atol=2e-5 * adapted.max())


def test_the_exact_periodic_state_across_the_wrap_converges_at_second_order() -> None:
    coarse = periodic_cell((16, 8))
    assert np.abs(coarse.ux_face[0]).max() > 0.5 * np.abs(coarse.ux_face).max()  # the flow crosses the wrap
    errors, spacing = [], []
    for n in (8, 16, 32, 64):
        field = periodic_cell((2 * n, n))
        density = steady_intruder(field, 2.0, model=MODEL, resolution="field", scheme="corrected", estimate_error=False).density
        errors.append(field.grid.integrate(np.abs(density - exact_intruder_density(field, 2.0, MODEL))))
        spacing.append(H / n)
    # measured: L1 errors 1.07e-2, 2.79e-3, 7.00e-4, 1.75e-4, order 1.98
    assert observed_order(spacing, errors) > 1.9
    assert errors[-1] < 2.5e-4


def test_a_transient_across_the_wrap_conserves_probability_and_stays_non_negative() -> None:
    field = periodic_chute(24, 12, u0=0.05)
    start = np.zeros(field.shape)
    start[-3:, 4:8] = 1.0  # next to x = L; the flow carries it through the wrap face
    evolution = evolve_intruder(field, 2.0, 1.0, start, dt=0.01, model=MODEL, estimate_error=False, n_snapshots=5)
    assert evolution.mass_error < 1e-13
    assert evolution.densities.min() >= 0.0
    for density in evolution.densities:
        assert field.grid.integrate(density) == pytest.approx(1.0, abs=1e-13)
    first_columns = [density[:3].sum() for density in evolution.densities]
    assert first_columns[0] == 0.0 and first_columns[-1] > 0.1 * evolution.densities[-1].sum()


def test_the_py_pde_rate_conserves_probability_across_the_wrap() -> None:
    field = periodic_chute(12, 8, u0=0.05)
    equation = popbal.IntruderPDE(field, 2.0, c=C, tau=TAU, segregation=LOWER)
    assert equation.grid.periodic == [True, False]
    state = equation.initial_state()
    state.data[:] = 0.0
    state.data[-1] = 1.0  # all in the last column: the wrap face feeds the first
    rate = equation.evolution_rate(state).data
    assert abs(np.sum(rate * field.grid.cell_area)) < 1e-12 * np.abs(rate * field.grid.cell_area).sum()
    assert rate[0].max() > 0.0


# ---------------------------------------------------------------------------- the mixture


def test_a_mixture_uniform_in_x_gives_the_one_column_solution() -> None:
    options = dict(c=C, tau=TAU, estimate_error=False, estimate_class_error=False, resolution="field")
    many = steady_mixture(periodic_chute(6), SIZES, FRACTIONS, **options).phi
    one = steady_mixture(periodic_chute(1), SIZES, FRACTIONS, **options).phi
    np.testing.assert_allclose(many, np.broadcast_to(one, many.shape), rtol=0, atol=1e-11)


def test_a_mixture_on_a_periodic_grid_keeps_its_sum_and_inventories() -> None:
    field = periodic_cell((16, 8))
    steady = steady_mixture(field, SIZES, FRACTIONS, c=C, tau=TAU, estimate_error=False, estimate_class_error=False, resolution="field")
    assert np.abs(steady.phi.sum(axis=-1) - 1.0).max() < 1e-13
    assert steady.inventory_error.max() < 1e-13 and steady.phi.min() > 0.0
    assert np.ptp(steady.phi[..., 0]) > 0.1  # it segregates
    evolution = evolve_mixture(field, SIZES, FRACTIONS, 0.5, dt=0.05, c=C, tau=TAU, estimate_error=False, n_snapshots=3, resolution="field")
    worst = evolution.worst_over_time()
    assert worst["max_inventory_error"] < 1e-13 and worst["sum_error"] < 1e-13 and worst["min_fraction"] > 0.0


# ---------------------------------------------------------------------------- the markers


def uniform_drift_tables(mask: np.ndarray | None = None) -> MarkerTables:
    nx, nz = 10, 4
    return MarkerTables.from_arrays(
        np.linspace(0, L, nx + 1),
        np.linspace(0, H, nz + 1),
        np.full((nx + 1, nz), 0.1),
        np.zeros((nx, nz + 1)),
        np.zeros((nx, nz)),
        mask,
        True,
    )


def test_a_marker_leaving_at_x_L_re_enters_at_x_0() -> None:
    tables = uniform_drift_tables()
    positions = np.array([[0.19, 0.05], [0.15, 0.02], [0.01, 0.07]])
    advance_markers(positions, tables.table, tables.geometry, tables.mask, tables.masked, 0.01, 20, 0, 1, False)
    # no diffusion: x advances by 0.1 m/s × 0.2 s and is folded into [0, L)
    np.testing.assert_allclose(positions[:, 0], [0.01, 0.17, 0.03], rtol=0, atol=1e-12)
    np.testing.assert_allclose(positions[:, 1], [0.05, 0.02, 0.07], rtol=0, atol=1e-15)


def test_a_mask_edge_at_the_wrap_reflects_markers() -> None:
    mask = np.ones((10, 4), dtype=bool)
    mask[0, :2] = False  # the first column's lower half is solid: the wrap face is a wall there
    tables = uniform_drift_tables(mask)
    positions = np.array([[0.19, 0.02], [0.19, 0.08]])
    advance_markers(positions, tables.table, tables.geometry, tables.mask, tables.masked, 0.15, 1, 0, 1, False)
    # 0.19 + 0.015 = 0.205: mirrored at x = L to 0.195 below, wrapped to 0.005 above
    np.testing.assert_allclose(positions[:, 0], [0.195, 0.005], rtol=0, atol=1e-12)


def test_marker_histograms_agree_with_the_eulerian_density_on_a_periodic_cell() -> None:
    field = periodic_cell((40, 20), p0=2e-2)
    tau = 0.05
    result = lagrangian_intruder(
        field, 2.0, n_markers=20_000, t_end=12.0, dt=0.01, noise_scheme="consistent", seed=13, c=C, tau=tau, segregation=LOWER
    )
    eulerian = steady_intruder(field, 2.0, c=C, tau=tau, segregation=LOWER).density
    counts, _, _ = np.histogram2d(result.positions[:, 0], result.positions[:, 1], bins=(np.linspace(0, L, 6), np.linspace(0, H, 5)))
    probabilities = (eulerian * field.grid.cell_area).reshape(5, 8, 4, 5).sum(axis=(1, 3)).ravel()
    assert np.abs(binomial_z(counts.ravel(), probabilities)).max() < Z_BOUND  # measured 2.3
    assert probabilities.max() > 1.5 * probabilities.min()  # a density that varies across the wrap


def test_ftle_refuses_a_periodic_field() -> None:
    with pytest.raises(InputError, match="periodic in x"):
        popbal.ftle(periodic_cell((8, 4)), 2.0, T=0.1, segregation=LOWER)
