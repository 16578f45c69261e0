"""Scharfetter–Gummel fluxes and the generator: conservation, M-matrix signs, both execution paths."""

from __future__ import annotations

import numpy as np
import pytest

import popbal
from popbal import IntruderTransport, SegregationModel, perpetual_avalanche
from popbal.operator import bernoulli, face_coefficients
from popbal.operator.kernels import density_rate
from popbal.operator.scharfetter_gummel import fitted_coefficients


def test_bernoulli_is_accurate_and_never_overflows() -> None:
    x = np.array([-700.0, -30.0, -1.0, -1e-7, 0.0, 1e-7, 1.0, 30.0, 700.0, 1e5])
    with np.errstate(over="ignore"):
        reference = np.where(x == 0, 1.0, x / np.expm1(np.where(x == 0, 1.0, x)))
    finite = np.abs(x) <= 30
    np.testing.assert_allclose(bernoulli(x)[finite], reference[finite], rtol=1e-14)
    assert np.all(np.isfinite(bernoulli(x))) and np.all(bernoulli(x) >= 0)
    # B(−x) − B(x) = x: the flux of a uniform density is pure advection
    np.testing.assert_allclose(bernoulli(-x) - bernoulli(x), x, rtol=1e-14, atol=1e-15)  # cancellation near 0


def test_fitted_coefficients_agree_with_each_bernoulli_evaluated_on_its_own() -> None:
    """``fitted_face`` evaluates one exponential and takes the other coefficient as ``B(|x|) + |x|``.

    Reference: each of ``B(−x)``, ``B(x)`` and ``B'(x)`` evaluated on its own, as numpy's ``x / expm1(x)``
    and the quotient rule, across the fitted range ``|x| ≤ 700``. Budget 4 ulp (relative 1e-15) on a and b,
    whose two roundings differ by the addition; 1e-12 relative to 1 on the slope terms (the code's series
    stops at x⁵ below |x| = 0.01, 1e-16 off there).
    """
    spacing, diffusivity = 0.01, 2e-3
    velocity = np.concatenate((-np.logspace(-9, np.log10(700), 400), [0.0], np.logspace(-9, np.log10(700), 400))) * diffusivity / spacing
    x = velocity * spacing / diffusivity  # the Péclet number as the code rounds it (e^x amplifies its rounding |x|-fold)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        direct = np.where(x == 0, 1.0, x / np.expm1(x))
        reflected = np.where(x == 0, 1.0, -x / np.expm1(-x))
        # B'(x): the quotient rule, and below |x| = 0.1 (where it cancels) the series of the Bernoulli numbers
        series = -0.5 + x / 6 - x**3 / 180 + x**5 / 5040 - x**7 / 151200
        slope = np.where(np.abs(x) < 0.1, series, (np.expm1(x) - x * np.exp(x)) / np.expm1(x) ** 2)
    coefficients = fitted_coefficients(velocity, np.full(x.size, diffusivity), np.full(x.size, spacing))
    scale = diffusivity / spacing
    finite = np.isfinite(slope)
    np.testing.assert_allclose(coefficients.a, scale * reflected, rtol=1e-15, atol=0)
    np.testing.assert_allclose(coefficients.b, scale * direct, rtol=1e-15, atol=0)
    np.testing.assert_allclose(coefficients.da_dv[finite], 1.0 + slope[finite], rtol=0, atol=1e-12)
    d_dD = (direct - x * slope) / spacing
    assert np.all(np.abs(coefficients.d_dD - d_dD)[finite] * spacing <= 1e-12 * (1.0 + np.abs(x[finite])))


def test_fick_coefficients_carry_a_uniform_density_exactly(rng: np.random.Generator) -> None:
    v = rng.normal(size=1000) * np.logspace(-12, 2, 1000)
    d = rng.random(1000) * 1e-3
    a, b = face_coefficients(v, d, d, d, np.full(1000, 0.01))
    # a − b equals v up to the rounding of a = b + v (one unit in the last place of a)
    assert np.all(np.abs((a - b) - v) <= np.spacing(np.maximum(a, b)))
    assert a.min() >= 0 and b.min() >= 0


def test_face_coefficients_fall_back_to_upwind_without_diffusion() -> None:
    v = np.array([0.3, -0.2])
    zero = np.zeros(2)
    a, b = face_coefficients(v, zero, zero, zero, np.ones(2))
    np.testing.assert_array_equal(a, [0.3, 0.0])
    np.testing.assert_array_equal(b, [0.0, 0.2])
    with pytest.raises(ValueError, match="unknown closure 'stratonovich'"):
        face_coefficients(v, zero, zero, zero, np.ones(2), "stratonovich")


@pytest.mark.parametrize("closure", ["fick", "ito"])
@pytest.mark.parametrize("ratio", [4.9, 1.0, 0.3])
def test_generator_columns_sum_to_zero_with_non_negative_rates(closure: str, ratio: float) -> None:
    field = perpetual_avalanche((62, 12))
    Q = IntruderTransport(field).generator(ratio, SegregationModel(closure=closure))
    scale = abs(Q).max()
    assert np.max(np.abs(np.asarray(Q.sum(axis=0)))) < 1e-14 * scale
    off_diagonal = Q - np.diag(Q.diagonal())
    assert off_diagonal.min() >= 0.0
    assert np.all(Q.diagonal() <= 0.0)


@pytest.mark.parametrize("closure", ["fick", "ito"])
def test_numba_kernel_matches_numpy_reference(closure: str, rng: np.random.Generator) -> None:
    field = perpetual_avalanche((31, 8))
    rates = IntruderTransport(field).rates(3.4, SegregationModel(closure=closure))
    area = field.grid.cell_area.ravel()
    density = rng.random(area.size)
    compiled = np.empty(area.size)
    density_rate(density, rates.lower, rates.upper, rates.forward, rates.backward, area, compiled)
    reference = rates.apply(density * area) / area
    np.testing.assert_allclose(compiled, reference, rtol=1e-13, atol=1e-13 * np.abs(reference).max())


def test_schemes_are_objects_with_their_order_and_positivity() -> None:
    from popbal.errors import InputError
    from popbal.operator import CentralDifferencing, CorrectedScheme, ExponentialFitting, solution_scheme

    corrected = solution_scheme("corrected")
    assert isinstance(corrected, CorrectedScheme) and (corrected.order, corrected.positive) == (2.0, True)
    assert solution_scheme(ExponentialFitting()).order == 1.0 and ExponentialFitting.positive
    assert CentralDifferencing.order == 2.0 and not CentralDifferencing.positive
    with pytest.raises(InputError, match="alone is not positive"):
        solution_scheme(CentralDifferencing())
    with pytest.raises(InputError, match="needs a positive base scheme"):
        CorrectedScheme(positive_scheme=CentralDifferencing())
    field = popbal.perpetual_avalanche((31, 6))
    by_name = popbal.steady_intruder(field, 3.4, resolution="field", scheme="corrected", estimate_error=False)
    by_object = popbal.steady_intruder(field, 3.4, resolution="field", scheme=CorrectedScheme(), estimate_error=False)
    np.testing.assert_array_equal(by_name.density, by_object.density)  # one code path, the same process
    assert by_name.info["scheme"] == "corrected"
