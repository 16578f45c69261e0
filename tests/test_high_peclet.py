"""Verification where the numerics are hard: an exact 2D state at cell Péclet number ~10³.

Rotation along the level sets of Φ = ln P at |ū| h / D ≈ 10³, plus a gradient drift
D∇Φ: ``P ∝ p^n`` exactly (see :func:`popbal.verification.rotating_cell_field`). Exponential fitting
alone is first order here and smears the peak; the corrected scheme converges at
second order and stays non-negative; its error estimate brackets the true error.
"""

from __future__ import annotations

import numpy as np
import pytest
from analytic import LOWER

from popbal import steady_intruder
from popbal.closures import SegregationModel
from popbal.numerics.accuracy import density_moments
from popbal.numerics.corrected import corrected_stationary_distribution
from popbal.operator import CentralDifferencing, IntruderTransport
from popbal.statistics import l1_distance
from popbal.verification import observed_order, power_law_density, rotating_cell_field

C, RATIO = 22.0, 0.5  # f = 2: the intruder collects where p is largest, the cell centre
EXPONENT = 50.0  # P ∝ p^n with n = (f − 1)/(c f τ)
TAU = (1.0 / RATIO - 1.0) / (C * (1.0 / RATIO) * EXPONENT)
PSI0 = 0.02  # m²/s: rotation speed ~0.6 m/s, cell Péclet number ~10³ on 64 × 32


def field_on(n: int):
    return rotating_cell_field((2 * n, n), psi0=PSI0)


def exact(field) -> np.ndarray:
    return power_law_density(field.grid, field.kinetic_pressure, EXPONENT)


def cell_peclet(field) -> float:
    speed = np.max(np.abs(field.ux_face))
    diffusivity = (1.0 / RATIO) * TAU * field.kinetic_pressure.max()
    return float(speed * field.grid.dx[0] / diffusivity)


def solve(field, scheme: str, estimate: bool = False):
    return steady_intruder(field, RATIO, c=C, tau=TAU, resolution="field", scheme=scheme, estimate_error=estimate, segregation=LOWER)


@pytest.fixture(scope="module")
def corrected_runs():
    return {n: solve(field_on(n), "corrected", estimate=n < 128) for n in (32, 64, 128)}


def test_the_case_is_at_high_cell_peclet_number() -> None:
    assert cell_peclet(field_on(32)) > 1e3


def test_corrected_scheme_converges_at_second_order(corrected_runs) -> None:
    ns = np.array(sorted(corrected_runs))
    errors = np.array([l1_distance(corrected_runs[n].field.grid, corrected_runs[n].density, exact(corrected_runs[n].field)) for n in ns])
    order = observed_order(1.0 / ns, errors)
    print(f"\nrotating cell at Pe ~1e3: corrected L1 errors {errors}, observed order {order:.2f}")
    assert order > 1.7
    assert errors[-1] < 0.02


def test_corrected_scheme_beats_exponential_fitting(corrected_runs) -> None:
    field = field_on(64)
    sg = l1_distance(field.grid, solve(field, "exponential_fitting").density, exact(field))
    corrected = l1_distance(field.grid, corrected_runs[64].density, exact(field))
    print(f"\n64 × 128 cells: L1 exponential fitting {sg:.3g}, corrected {corrected:.3g}")
    assert corrected < sg / 5


def test_corrected_density_is_a_probability_distribution(corrected_runs) -> None:
    for result in corrected_runs.values():
        assert result.density.min() > 0.0
        assert result.total_probability()[0] == pytest.approx(1.0, abs=1e-13)


def test_corrected_generator_is_positive_and_conservative() -> None:
    field = field_on(32)
    params = SegregationModel(c=C, tau=TAU, segregation=LOWER)
    transport = IntruderTransport(field)
    low = transport.rates(RATIO, params)
    high = transport.rates(RATIO, params, CentralDifferencing())
    assert high.backward.min() < 0  # central alone is not positive here
    solve_ = corrected_stationary_distribution(low, high, transport.active)
    q = solve_.generator.tocoo()
    off_diagonal = q.data[q.row != q.col]
    assert off_diagonal.min() >= 0.0
    column_sums = np.asarray(solve_.generator.sum(axis=0)).ravel()
    assert np.max(np.abs(column_sums)) < 1e-12 * np.max(np.abs(q.data))
    assert solve_.change < 1e-4


def test_error_estimate_brackets_the_true_error(corrected_runs) -> None:
    """Within a factor of 3 in L1 and in the widths, on every grid of the study."""
    for n, result in corrected_runs.items():
        if not result.estimates:
            continue
        field = result.field
        truth = exact(field)
        true_l1 = l1_distance(field.grid, result.density, truth)
        m, m_true = density_moments(field.grid, result.density), density_moments(field.grid, truth)
        estimate = result.error_estimate
        true_std = abs(m.std_x - m_true.std_x)
        print(f"\nn = {n}: L1 true {true_l1:.3g} estimated {estimate.l1:.3g}; std_x true {true_std:.3g} estimated {estimate.std_x:.3g}")
        assert true_l1 / 3 <= estimate.l1 <= 3 * true_l1
        assert abs(m.std_x - m_true.std_x) / 3 <= estimate.std_x <= 3 * abs(m.std_x - m_true.std_x)
