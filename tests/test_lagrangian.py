"""Lagrangian markers: interpolation, random numbers, determinism, and the closures each scheme matches.

Statistical checks compare marker counts in bins with their expectations
through binomial z-scores ``(n_i − N p_i) / √(N p_i (1 − p_i))``. The bound
:data:`Z_BOUND` = 5.5 is exceeded by one bin with probability 3.8e-8, so by any
of at most 25 bins with probability < 1e-6; the seeds are fixed, so the
tests are deterministic as well.
"""

from __future__ import annotations

import argparse
import json

import numba
import numpy as np
import pytest
from analytic import LOWER
from scipy import integrate, stats

import popbal
from popbal.commands import lagrangian as lagrangian_command
from popbal.io.vtk import read_grid_vtu
from popbal.lagrangian import (
    MarkerTables,
    bin_probabilities,
    lagrangian_intruder,
    marker_l1,
    systematic_l2,
)
from popbal.lagrangian.interpolation import (
    cubic_convolution,
    cubic_table,
    evaluate_table,
)
from popbal.lagrangian.random import stream_normals
from popbal.verification import column_field, rotating_cell_field

Z_BOUND = 5.5


def binomial_z(counts: np.ndarray, probabilities: np.ndarray) -> np.ndarray:
    """z-scores of bin counts against a multinomial with the given bin probabilities."""
    total = counts.sum()
    return (counts - total * probabilities) / np.sqrt(total * probabilities * (1 - probabilities))


def falling_column(pressure_top: float, depth: float = 0.01) -> popbal.KinematicField:
    """Still 1D column of 40 cells with ``p_k = p_top (3 − 2 z/H)``: falling with height."""
    return column_field(lambda z: pressure_top * (3.0 - 2.0 * z / depth), 40, depth)


def column_counts(result, n_bins: int) -> tuple[np.ndarray, np.ndarray]:
    """Marker counts in ``n_bins`` equal z-bins of the column, and the bin edges (m)."""
    edges = np.linspace(result.field.grid.z_edges[0], result.field.grid.z_edges[-1], n_bins + 1)
    counts, _ = np.histogram(result.positions[:, 1], bins=edges)
    return counts, edges


def profile_probabilities(profile, edges: np.ndarray) -> np.ndarray:
    """Bin probabilities of the unnormalised density ``profile(z)``."""
    mass = np.array([integrate.quad(profile, a, b)[0] for a, b in zip(edges[:-1], edges[1:])])
    return mass / mass.sum()


# ---------------------------------------------------------------------------- interpolation
def test_compiled_table_matches_numpy_reference(rng):
    values = rng.normal(size=(9, 6))
    s = rng.uniform(-0.5, 8.5, 500)
    u = rng.uniform(-0.5, 5.5, 500)
    compiled = evaluate_table(cubic_table(values), s, u)[:, 0]
    np.testing.assert_allclose(compiled, cubic_convolution(values, s, u), rtol=0, atol=1e-12)  # round-off


def test_interpolation_is_exact_for_quadratics_up_to_the_walls(rng):
    def quadratic(s, u):
        return 1.0 + 0.3 * s - 0.2 * u + 0.1 * s**2 - 0.05 * s * u + 0.07 * u**2

    nodes_s, nodes_u = np.meshgrid(np.arange(7.0), np.arange(5.0), indexing="ij")
    s = rng.uniform(-0.5, 6.5, 400)  # includes the half cells beyond the outer nodes
    u = rng.uniform(-0.5, 4.5, 400)
    result = evaluate_table(cubic_table(quadratic(nodes_s, nodes_u)), s, u)
    np.testing.assert_allclose(result[:, 0], quadratic(s, u), atol=1e-12)  # round-off
    np.testing.assert_allclose(result[:, 1], 0.3 + 0.2 * s - 0.05 * u, atol=1e-12)
    np.testing.assert_allclose(result[:, 2], -0.2 - 0.05 * s + 0.14 * u, atol=1e-12)


def test_interpolation_is_third_order():
    errors = []
    for n in (16, 32, 64):
        centres = (np.arange(n) + 0.5) / n
        values = np.sin(3 * centres)[:, None] * np.cos(2 * centres)[None, :]
        x = np.linspace(0.01, 0.99, 997)
        exact = np.sin(3 * x) * np.cos(2 * x[::-1])
        errors.append(np.abs(evaluate_table(cubic_table(values), x * n - 0.5, x[::-1] * n - 0.5)[:, 0] - exact).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 2.7), orders  # third order, less a little near the extrapolated walls


def test_marker_tables_interpolate_the_eulerian_drift():
    field = popbal.perpetual_avalanche((62, 12))
    params = popbal.SegregationModel()
    tables = MarkerTables.intruder(field, 3.4, params)
    x_faces, _ = field.grid.faces.scatter(popbal.IntruderTransport(field).face_drift(3.4, params), field.shape)
    i, j = np.meshgrid(np.arange(63.0), np.arange(12.0) + 0.5, indexing="ij")
    at_x_faces = evaluate_table(tables.table, i.ravel(), j.ravel(), 0)[:, 0].reshape(i.shape)
    # the corner-lattice interpolant passes close to the face values; walls are exactly impermeable
    assert np.abs(at_x_faces - x_faces).max() < 0.02 * np.abs(x_faces).max()
    assert np.all(at_x_faces[[0, -1]] == 0.0)


# ---------------------------------------------------------------------------- random numbers
def test_counter_based_normals_are_standard_normal():
    draws = stream_normals(7, 2000, 100).reshape(-1, 2)
    n = draws.shape[0]
    for column in draws.T:
        assert abs(column.mean()) * np.sqrt(n) < Z_BOUND
        assert abs(column.var() - 1.0) / np.sqrt(2.0 / n) < Z_BOUND
        assert abs(np.mean(column**4) - 3.0) / np.sqrt(96.0 / n) < Z_BOUND  # Var(ξ⁴) = 105 − 9
    assert abs(np.mean(draws[:, 0] * draws[:, 1])) * np.sqrt(n) < Z_BOUND


def test_ziggurat_normals_have_the_normal_tail_and_distribution():
    draws = stream_normals(11, 4000, 250).ravel()
    # beyond the base strip edge R the ziggurat samples its tail separately; |ξ| > 2 covers the wedges
    for edge in (2.0, 3.442619855899, 4.5):
        p = 2.0 * stats.norm.sf(edge)
        z = (np.sum(np.abs(draws) > edge) - draws.size * p) / np.sqrt(draws.size * p * (1 - p))
        assert abs(z) < Z_BOUND, edge
    # a Kolmogorov–Smirnov p-value below 1e-6 would reject normality at the Z_BOUND level
    assert stats.kstest(draws, "norm").pvalue > 1e-6


def test_results_do_not_depend_on_threads_chunks_or_marker_count():
    field = popbal.perpetual_avalanche((62, 12))
    options = dict(t_end=1.0, dt=0.01, noise_scheme="consistent", seed=3, tau=0.01)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        single = lagrangian_intruder(field, 2.1, n_markers=300, **options).positions
    finally:
        numba.set_num_threads(threads)
    many = lagrangian_intruder(field, 2.1, n_markers=300, **options, snapshot_times=[0.13, 0.5]).positions
    np.testing.assert_array_equal(single, many)
    bigger = lagrangian_intruder(field, 2.1, n_markers=1000, **options).positions
    np.testing.assert_array_equal(bigger[:300], single)


# ---------------------------------------------------------------------------- physics
def test_consistent_markers_reproduce_the_exact_fick_column_steady_state():
    # fick: zero flux P û − D P' = 0 with û = −(1 − f) p'/c and D = f τ p gives P ∝ p^(−α)
    field = falling_column(pressure_top=1e-2)
    f, c, tau = 0.5, 22.0, 0.02
    alpha = (1 - f) / (c * f * tau)
    result = lagrangian_intruder(
        field,
        1 / f,
        n_markers=20_000,
        t_end=2.0,
        dt=1e-3,
        noise_scheme="consistent",
        seed=11,
        c=c,
        tau=tau,
        segregation=LOWER,
    )
    counts, edges = column_counts(result, 10)
    exact = profile_probabilities(lambda z: (3.0 - 2.0 * z / 0.01) ** -alpha, edges)
    assert np.abs(binomial_z(counts, exact)).max() < Z_BOUND
    assert counts[-1] > 3 * counts[0]  # the large intruder rises towards low kinetic pressure


def test_consistent_markers_reproduce_the_exact_steady_state_of_a_rotating_cell():
    # the flow runs along the level sets of p, so the fick steady state is P ∝ p^(−α) as in a column
    field = rotating_cell_field((40, 20), p0=2e-2)
    f, c, tau = 0.5, 22.0, 0.05
    alpha = (1 - f) / (c * f * tau)
    result = lagrangian_intruder(
        field,
        1 / f,
        n_markers=20_000,
        t_end=12.0,
        dt=0.01,
        noise_scheme="consistent",
        seed=13,
        c=c,
        tau=tau,
        segregation=LOWER,
    )
    x = (np.arange(400) + 0.5) / 400 * 0.2
    z = (np.arange(200) + 0.5) / 200 * 0.1
    exact = (1.0 + np.outer(np.sin(np.pi * x / 0.2), np.sin(np.pi * z / 0.1))) ** -alpha
    probabilities = exact.reshape(5, 80, 4, 50).sum(axis=(1, 3)).ravel() / exact.sum()
    counts, _, _ = np.histogram2d(result.positions[:, 0], result.positions[:, 1], bins=(np.linspace(0, 0.2, 6), np.linspace(0, 0.1, 5)))
    assert np.abs(binomial_z(counts.ravel(), probabilities)).max() < Z_BOUND


def test_f1_consistent_markers_stay_well_mixed():
    field = popbal.perpetual_avalanche((124, 25))
    result = lagrangian_intruder(field, 1.0, n_markers=20_000, t_end=3.0, dt=0.01, noise_scheme="consistent", seed=5, tau=0.05)
    x_edges = np.linspace(0, field.grid.x_edges[-1], 9)
    z_edges = np.linspace(0, field.grid.z_edges[-1], 5)
    counts, _, _ = np.histogram2d(result.positions[:, 0], result.positions[:, 1], bins=(x_edges, z_edges))
    assert np.abs(binomial_z(counts.ravel(), np.full(32, 1 / 32))).max() < Z_BOUND


def test_f1_paper_markers_drift_to_low_diffusivity_as_the_ito_density_predicts():
    # ito with û = 0: zero flux −(D P)' = 0, so P ∝ 1/D ∝ 1/p: more markers where D is low (the top)
    field = falling_column(pressure_top=0.1)
    result = lagrangian_intruder(field, 1.0, n_markers=20_000, t_end=1.5, dt=1e-3, noise_scheme="paper", seed=2)
    assert result.params.closure == "ito" and result.params.tau == pytest.approx(5e-4)
    counts, edges = column_counts(result, 10)
    exact = profile_probabilities(lambda z: 1.0 / (3.0 - 2.0 * z / 0.01), edges)
    assert np.abs(binomial_z(counts, exact)).max() < Z_BOUND
    eulerian = popbal.steady_intruder(field, 1.0, tau=result.params.tau, closure="ito")
    per_cell = (eulerian.density * field.grid.cell_area).sum(axis=0)
    eulerian_bins = per_cell.reshape(10, -1).sum(axis=1)
    assert np.abs(binomial_z(counts, eulerian_bins)).max() < Z_BOUND
    top_half = counts[5:].sum() / counts.sum()
    assert top_half - 0.5 > Z_BOUND * 0.5 / np.sqrt(counts.sum())


def test_masked_cells_reflect_markers_and_keep_a_tracer_mixed():
    mask = np.ones((20, 10), dtype=bool)
    mask[12:, 6:] = False  # an L-shaped bed
    grid = popbal.RectilinearGrid.uniform((20, 10), 0.02, 0.01, mask=mask)
    pressure = np.broadcast_to(1e-2 * (2.0 - grid.z / 0.01), grid.shape).copy()
    field = popbal.KinematicField(grid, np.zeros((21, 10)), np.zeros((20, 11)), pressure, np.zeros(grid.shape), pressure)
    result = lagrangian_intruder(field, 1.0, n_markers=20_000, t_end=0.5, dt=1e-3, noise_scheme="consistent", seed=9, tau=0.02)
    density = result.histogram()
    assert np.all(density[~mask] == 0.0)
    counts = (density * grid.cell_area * result.n_markers).reshape(5, 4, 5, 2).sum(axis=(1, 3)).ravel()
    areas = (grid.cell_area * mask).reshape(5, 4, 5, 2).sum(axis=(1, 3)).ravel()
    keep = areas > 0
    assert np.abs(binomial_z(np.round(counts[keep]), areas[keep] / areas.sum())).max() < Z_BOUND


# ---------------------------------------------------------------------------- results and inputs
def test_histogram_is_normalised_like_steady_intruder():
    field = popbal.perpetual_avalanche((62, 12))
    result = lagrangian_intruder(field, 3.4, n_markers=2000, t_end=0.5, dt=0.01, noise_scheme="consistent")
    assert field.grid.integrate(result.histogram()) == pytest.approx(1.0, abs=1e-12)
    assert result.histogram(n_markers=100).sum() * field.grid.cell_area[0, 0] == pytest.approx(1.0)
    assert result.positions.shape == (2000, 2)


def test_given_initial_positions_are_used():
    field = popbal.perpetual_avalanche((62, 12))
    start = np.array([[0.1, 0.05], [0.3, 0.02]])
    result = lagrangian_intruder(field, 3.4, initial=start, t_end=0.1, dt=0.01, noise_scheme="consistent")
    assert result.n_markers == 2
    assert np.all(np.abs(result.positions - start) < 0.05)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(noise_scheme="naive"), "unknown noise_scheme"),
        (dict(n_markers=0), "n_markers"),
        (dict(n_markers=2.5), "n_markers"),
        (dict(dt=0.0), "dt"),
        (dict(dt=-1.0, noise_scheme="consistent"), "dt"),
        (dict(t_end=np.nan), "t_end"),
        (dict(seed=-1), "seed"),
        (dict(dt=0.01, tau=1e-3), "tau = dt/2"),
        (dict(initial=np.array([[0.6, 0.05]])), "outside the bed"),
        (dict(initial=np.zeros((3, 3))), "shape"),
        (dict(initial=np.array([[np.nan, 0.05]])), "NaN"),
        (dict(initial="gaussian"), "unknown initial"),
        (dict(snapshot_times=[200.0]), "after t_end"),
        (dict(c=0.0), "c"),
    ],
)
def test_bad_input_raises_a_clear_value_error(kwargs, message):
    field = popbal.perpetual_avalanche((31, 6))
    options = dict(n_markers=10, t_end=0.1)
    options.update(kwargs)
    with pytest.raises(ValueError, match=message):
        lagrangian_intruder(field, 3.4, **options)


def test_non_uniform_grid_is_refused():
    grid = popbal.RectilinearGrid(np.array([0.0, 0.1, 0.3]), np.array([0.0, 0.05, 0.1]))
    field = popbal.KinematicField(grid, np.zeros((3, 2)), np.zeros((2, 3)), np.ones((2, 2)), np.zeros((2, 2)), np.ones((2, 2)))
    with pytest.raises(ValueError, match="uniform grid"):
        lagrangian_intruder(field, 2.0, n_markers=10, t_end=0.1)


def test_command_writes_png_vtu_and_summary(tmp_path):
    parser = argparse.ArgumentParser()
    lagrangian_command.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(
        [
            "lagrangian",
            "--grid",
            "62x12",
            "--markers",
            "500",
            "--t-end",
            "0.5",
            "--ratio",
            "3.4,1.2",
            "--noise-scheme",
            "consistent",
            "--out",
            str(tmp_path),
        ]
    )
    assert args.run(args) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [entry["size_ratio"] for entry in summary["sizes"]] == [3.4, 1.2]
    assert summary["configuration"]["matched_closure"] == "fick"
    assert (tmp_path / "lagrangian.png").is_file() and (tmp_path / "lagrangian_s3p4.vtu").is_file()


def test_a_run_writes_its_histogram_as_intruder_files(tmp_path):
    field = popbal.perpetual_avalanche((31, 6))
    run = lagrangian_intruder(field, 2.1, n_markers=300, t_end=0.1, dt=0.01, noise_scheme="consistent", seed=4)
    summary = run.write(tmp_path, {"configuration": {"command": "test"}})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lagrangian.png", "lagrangian_s2p1.vtu", "summary.json"]
    assert summary == json.loads((tmp_path / "summary.json").read_text())
    entry = summary["sizes"][0]
    assert (entry["size_ratio"], entry["n_markers"], entry["n_steps"]) == (2.1, 300, 10)
    _, _, cells, _ = read_grid_vtu(tmp_path / "lagrangian_s2p1.vtu")
    np.testing.assert_allclose(cells["density"], run.histogram(), rtol=1e-12, atol=0)
    with pytest.raises(TypeError, match="LagrangianIntruder runs only"):
        popbal.LagrangianIntruder.write_runs([], tmp_path)


def test_marker_l1_compares_on_whole_cell_bins():
    field = popbal.perpetual_avalanche((62, 12))
    result = lagrangian_intruder(field, 1.0, n_markers=4000, t_end=0.05, dt=0.01, noise_scheme="consistent")
    uniform = np.where(field.mask, 1.0 / field.grid.integrate(np.ones(field.shape)), 0.0)
    probabilities = bin_probabilities(field.grid, uniform, (31, 4))
    assert probabilities.sum() == pytest.approx(1.0)
    # a uniform start barely moves in 0.05 s: the L1 distance is the sampling noise, ≈ Σ √(2 p / (π N))
    expected = np.sum(np.sqrt(2 * probabilities / (np.pi * 4000)))
    assert 0.5 * expected < marker_l1(result, field.grid, uniform, (31, 4)) < 1.5 * expected
    with pytest.raises(ValueError, match="whole blocks"):
        bin_probabilities(field.grid, uniform, (5, 5))
    # the systematic L2 part removes the sampling noise: ≈ 0 against the truth, the bias against a tilted density
    estimate, error = systematic_l2(result, field.grid, uniform, (31, 4))
    assert abs(estimate) < Z_BOUND * error
    tilt = uniform * (1.0 + 0.3 * (field.grid.x[:, None] / 0.496 - 0.5))
    bias2 = np.sum((bin_probabilities(field.grid, tilt, (31, 4)) - probabilities) ** 2)
    estimate, error = systematic_l2(result, field.grid, tilt, (31, 4))
    assert abs(estimate - bias2) < Z_BOUND * error
