"""Finite-time Lyapunov exponents: a linear saddle, the Cauchy–Green eigenvalue, the default field."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

import popbal
from popbal.commands import ftle as ftle_command
from popbal.io.vtk import read_grid_vtu
from popbal.lagrangian import MarkerTables, cauchy_green_ftle, flow_map_ftle, ftle


def saddle_tables(rate: float) -> MarkerTables:
    """Linear saddle ``u = a x, w = −a z`` on [−1, 1]², sampled on faces (cubic interpolation is exact)."""
    edges = np.linspace(-1.0, 1.0, 21)
    centres = 0.5 * (edges[1:] + edges[:-1])
    velocity_x = np.broadcast_to(rate * edges[:, None], (21, 20))
    velocity_z = np.broadcast_to(-rate * edges[None, :], (20, 21))
    return MarkerTables.from_arrays(edges, edges, velocity_x, velocity_z, np.zeros((centres.size, centres.size)))


@pytest.mark.parametrize("direction", ["forward", "backward"])
def test_ftle_of_a_linear_saddle_is_its_rate(direction):
    rate = 0.8
    seeds = popbal.RectilinearGrid.uniform((5, 4), 0.2, 0.2)
    shifted = popbal.RectilinearGrid(seeds.x_edges - 0.1, seeds.z_edges - 0.1)
    result = flow_map_ftle(saddle_tables(rate), shifted, horizon=2.0, direction=direction, dt=0.01)
    # RK4 on a linear flow: relative error of the growth factor (a Δt)^5/120 per step
    np.testing.assert_allclose(result.exponent, rate, rtol=1e-9)
    stretched = 0 if direction == "forward" else 1
    start = np.meshgrid(shifted.x, shifted.z, indexing="ij")[stretched]
    np.testing.assert_allclose(result.final_positions[..., stretched], start * np.exp(rate * 2.0), rtol=1e-9, atol=1e-14)


def test_cauchy_green_ftle_of_an_affine_map():
    seeds = popbal.RectilinearGrid.uniform((6, 5), 1.0, 1.0)
    X, Z = np.meshgrid(seeds.x, seeds.z, indexing="ij")
    gradient = np.array([[2.0, 1.0], [0.0, 0.5]])
    images = np.stack((gradient[0, 0] * X + gradient[0, 1] * Z, gradient[1, 0] * X + gradient[1, 1] * Z), axis=-1)
    largest = np.linalg.eigvalsh(gradient.T @ gradient).max()
    np.testing.assert_allclose(cauchy_green_ftle(seeds, images, 3.0), np.log(np.sqrt(largest)) / 3.0, rtol=1e-12)


def test_large_intruders_have_a_contracting_attractor():
    field = popbal.perpetual_avalanche((62, 12))
    result = ftle(field, 3.0, T=10.0, seeds=(31, 6), dt=0.02)
    assert result.exponent.shape == (31, 6) and np.all(np.isfinite(result.exponent))
    assert result.exponent.min() < 0  # ∇·û < 0 near the attractor: contraction in every direction


def test_clamp_sets_only_the_negative_exponents_to_zero():
    field = popbal.perpetual_avalanche((62, 12))
    kept = ftle(field, 3.0, T=10.0, direction="backward", seeds=(31, 6), dt=0.02)
    clamped = ftle(field, 3.0, T=10.0, direction="backward", seeds=(31, 6), dt=0.02, clamp=True)
    assert kept.exponent.min() < 0 and not kept.clamped and clamped.clamped
    np.testing.assert_array_equal(clamped.exponent, np.maximum(kept.exponent, 0.0))
    np.testing.assert_array_equal(clamped.final_positions, kept.final_positions)


def test_direction_is_the_sign_of_the_signed_horizon():
    # backward over T is forward over T in the reversed drift: the saddle's stretching axis swaps
    seeds = popbal.RectilinearGrid(np.linspace(-0.3, 0.3, 4), np.linspace(-0.3, 0.3, 4))
    backward = flow_map_ftle(saddle_tables(0.8), seeds, horizon=1.0, direction="backward", dt=0.01)
    reversed_forward = flow_map_ftle(saddle_tables(-0.8), seeds, horizon=1.0, direction="forward", dt=0.01)
    np.testing.assert_allclose(backward.final_positions, reversed_forward.final_positions, rtol=1e-12, atol=1e-15)
    assert backward.signed_horizon == -1.0 and reversed_forward.signed_horizon == 1.0
    with pytest.raises(ValueError, match=r"for the signed time T = -45 pass T=45, direction='backward'"):
        ftle(popbal.perpetual_avalanche((31, 6)), 3.0, T=-45)


@pytest.mark.parametrize(
    "kwargs, message",
    [(dict(direction="sideways"), "unknown direction"), (dict(T=0.0), "T"), (dict(seeds=(1, 4)), "seeds"), (dict(dt=-0.1), "dt")],
)
def test_bad_ftle_input_raises_value_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ftle(popbal.perpetual_avalanche((31, 6)), 3.0, **kwargs)


def test_ftle_command_writes_outputs(tmp_path):
    parser = argparse.ArgumentParser()
    ftle_command.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["ftle", "--grid", "62x12", "--T", "2", "--seeds", "31x6", "--out", str(tmp_path)])
    assert args.run(args) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    # the command's numbers are those of the API on the same field (the markers are deterministic)
    expected = ftle(popbal.perpetual_avalanche((62, 12)), 3.0, T=2.0, seeds=(31, 6)).exponent
    assert summary["ftle_min"] == pytest.approx(expected.min(), rel=1e-12)
    assert summary["ftle_max"] == pytest.approx(expected.max(), rel=1e-12)
    assert summary["ftle_mean"] == pytest.approx(expected.mean(), rel=1e-12)
    assert summary["fraction_negative"] == pytest.approx(np.mean(expected < 0))
    assert (tmp_path / "ftle_s3_forward.png").is_file()
    _, _, cells, _ = read_grid_vtu(tmp_path / "ftle_s3_forward.vtu")
    np.testing.assert_allclose(cells["ftle"], expected, rtol=1e-12, atol=0)
