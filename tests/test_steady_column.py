"""1D column: discrete equilibrium exactness, convergence to the continuous state, direction."""

from __future__ import annotations

import numpy as np
import pytest
from analytic import LOWER

from popbal import steady_intruder
from popbal.verification import column_field, observed_order

C, TAU = 22.0, 0.02
DECAY = 0.04  # m, decay length of the kinetic pressure with height


#: The first-order scheme on the column's own grid, with the closure the exact states are written for.
ON_FIELD_GRID = {"resolution": "field", "scheme": "exponential_fitting", "segregation": LOWER}


def falling_pressure(z: np.ndarray) -> np.ndarray:
    """Kinetic pressure that falls with height, m²/s²."""
    return 5e-3 * np.exp(-z / DECAY)


def wavy_pressure(z: np.ndarray) -> np.ndarray:
    return 2e-3 * (1.5 + np.sin(40.0 * z))


@pytest.mark.parametrize("closure", ["fick", "ito"])
@pytest.mark.parametrize("ratio", [0.5, 2.0, 4.9])
def test_discrete_equilibrium_is_exact(closure: str, ratio: float) -> None:
    """P_{i+1}/P_i = exp(Pe_face) (fick), times D_i/D_{i+1} (ito), to round-off."""
    field = column_field(wavy_pressure, 40)
    density = steady_intruder(field, ratio, c=C, tau=TAU, closure=closure, **ON_FIELD_GRID).density[0]
    p = field.kinetic_pressure[0]
    f = 1.0 / ratio
    h = np.diff(field.z)
    velocity = -(1.0 - f) / C * np.diff(p) / h
    face_d = f * TAU * 0.5 * (p[1:] + p[:-1])
    expected = velocity * h / face_d
    if closure == "ito":
        expected += np.log(p[:-1] / p[1:])
    # round-off: the LU solve loses a few digits across 40 cells and a density range up to e^30
    np.testing.assert_allclose(np.log(density[1:] / density[:-1]), expected, rtol=0, atol=1e-10)


def exact_column_density(z: np.ndarray, ratio: float, closure: str, depth: float = 0.1) -> np.ndarray:
    """Normalised continuous steady state P ∝ exp(∫ v/D) (fick) or exp(∫ v/D)/D (ito)."""
    f = 1.0 / ratio
    alpha = (1.0 - f) / (C * f * TAU)  # P ∝ p^(−α) for fick
    rate = (alpha + (1.0 if closure == "ito" else 0.0)) / DECAY  # P ∝ exp(rate · z)
    return rate * np.exp(rate * z) / np.expm1(rate * depth) / 0.01  # ∫ over the 0.01 m wide column = 1


@pytest.mark.parametrize("closure", ["fick", "ito"])
def test_column_converges_to_continuous_state(closure: str) -> None:
    sizes = np.array([10, 20, 40, 80, 160])
    errors = []
    for n in sizes:
        field = column_field(falling_pressure, int(n))
        density = steady_intruder(field, 2.0, c=C, tau=TAU, closure=closure, **ON_FIELD_GRID).density[0]
        exact = exact_column_density(field.z, 2.0, closure)
        errors.append(np.sum(np.abs(density - exact) * field.grid.cell_area[0]))
    order = observed_order(1.0 / sizes, np.array(errors))
    print(f"\n1D column, {closure}: L1 errors {np.array(errors)}, observed order {order:.3f}")
    assert order > 1.9  # Scharfetter–Gummel with midpoint face data: second order


def test_large_grains_rise_and_small_grains_sink() -> None:
    """Kinetic pressure falls with height: large intruders collect at the top, small at the bottom."""
    field = column_field(falling_pressure, 50)
    densities = steady_intruder(field, [3.0, 1.0, 1 / 1.5], c=C, tau=1e-3, **ON_FIELD_GRID).density[0]
    mean_height = densities.T @ field.z / densities.sum(axis=0)
    assert mean_height[0] > 0.09 and mean_height[2] < 0.02
    assert mean_height[1] == pytest.approx(0.05, abs=1e-12)


def test_ito_spurious_drift_can_send_small_grains_up() -> None:
    """With a long correlation time, −∇D beats the segregation velocity of small grains under ito."""
    field = column_field(falling_pressure, 50)
    fick = steady_intruder(field, 0.8, c=C, tau=0.05, closure="fick", **ON_FIELD_GRID).density[0]
    ito = steady_intruder(field, 0.8, c=C, tau=0.05, closure="ito", **ON_FIELD_GRID).density[0]
    assert fick @ field.z / fick.sum() < 0.05 < ito @ field.z / ito.sum()
