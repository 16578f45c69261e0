"""A measured shear rate carried by a field: the single column of a flow uniform and periodic along x.

Such a column has walls for x-faces, so its face velocities carry no ū_x and no γ̇; the
measured |γ̇| stands in for it in every shear-rate law, is stored in field files, and is
carried onto refined grids.
"""

from __future__ import annotations

import numpy as np
import pytest

from popbal import InputError, KinematicField, SegregationModel, load_field, save_field, steady_intruder
from popbal.closures import KineticStressDiffusivity, ShearGravitySegregation
from popbal.fields.grid import RectilinearGrid
from popbal.fields.reconstruction import reconstructed_field, subdivide_edges

DEPTH, N = 0.1, 200
PRESSURE, RATE, TAU = 1e-3, 20.0, 0.01  # m²/s², 1/s, s


def column(rate: np.ndarray | float | None, n: int = N) -> KinematicField:
    grid = RectilinearGrid(np.array([0.0, 0.01]), np.linspace(0.0, DEPTH, n + 1))
    p = np.full(grid.shape, PRESSURE)
    shear = None if rate is None else np.broadcast_to(rate, grid.shape)
    return KinematicField.from_stream_function(grid, np.zeros((2, n + 1)), p, np.zeros_like(p), p, measured_shear_rate=shear)


def test_the_measured_rate_is_the_fields_shear_rate_and_bad_values_are_named() -> None:
    assert np.all(column(None).shear_rate == 0.0)  # a column has no ū_x: no shear rate of its own
    z = column(None).z
    field = column(RATE * (1 + z / DEPTH)[None, :])
    assert np.allclose(field.shear_rate[0], RATE * (1 + z / DEPTH), rtol=1e-15)
    with pytest.raises(InputError, match="measured_shear_rate must be >= 0"):
        column(-1.0)
    with pytest.raises(InputError, match="measured_shear_rate"):
        column(np.where(np.arange(N) == 3, np.nan, RATE)[None, :])


def test_the_measured_rate_survives_a_field_file_and_a_refined_grid(tmp_path) -> None:
    z = column(None).z
    field = column(RATE * (1 + z / DEPTH)[None, :])
    again = load_field(save_field(field, tmp_path / "column.vtu"))
    assert np.allclose(again.shear_rate, field.shear_rate, rtol=1e-12, atol=0)  # float64 in the file: round-off only
    fine = reconstructed_field(field, field.grid.x_edges, subdivide_edges(field.grid.z_edges, np.full(N, 2))[0])
    assert fine.measured_shear_rate is not None and fine.shape == (1, 2 * N)
    rate = fine.shear_rate[0]
    assert rate.min() >= field.shear_rate.min() and rate.max() <= field.shear_rate.max()
    assert np.allclose(rate[1:-1], RATE * (1 + fine.z[1:-1] / DEPTH), rtol=1e-3)  # a linear profile, interpolated


def test_a_shear_gravity_column_reaches_its_exact_exponential_state() -> None:
    """Uniform γ̇ and D: the zero-flux state is ``P ∝ exp(û z / D)`` with ``û = B γ̇ s̄ ln R``, ``D = τ tr K / 2``."""
    B, grain, ratio = 0.02, 2e-3, 2.0
    law = ShearGravitySegregation(B=B, grain_size=grain, tilt=0.0)
    model = SegregationModel(tau=TAU, segregation=law, diffusivity=KineticStressDiffusivity(size_exponent=0.0))
    slope = B * RATE * grain * np.log(ratio) / (TAU * PRESSURE)  # 1/m: 55.5, the density rises e-fold in 18 mm
    errors = []
    for n in (25, 50, 100):
        field = column(RATE, n)
        density = steady_intruder(field, ratio, model=model, resolution="field", estimate_error=False).density_xzs[0, :, 0]
        edges = field.grid.z_edges
        exact = np.diff(np.exp(slope * edges)) / (np.exp(slope * DEPTH) - 1.0)  # cell masses of the exact state
        errors.append(np.abs(density * np.diff(edges) * 0.01 - exact).sum())  # P in 1/m², the column 0.01 m wide
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert errors[-1] < 2e-3 and np.all(orders > 1.8)  # the corrected scheme is second order
