"""Size classes of a mixture: explicit, log-normal and uniform, and the argument checks."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import ndtr

from popbal import perpetual_avalanche
from popbal.closures import SegregationModel
from popbal.mixture import MixtureComposition, harmonic_mean_size, mean_size, size_classes, steady_mixture
from popbal.mixture.size_classes import LOGNORMAL_SPAN


def test_explicit_classes_keep_their_order_and_fractions() -> None:
    classes = size_classes([2.0, 1.0, 3.0], [0.2, 0.5, 0.3])
    np.testing.assert_array_equal(classes.sizes, [2.0, 1.0, 3.0])
    np.testing.assert_allclose(classes.fractions, [0.2, 0.5, 0.3], rtol=0, atol=1e-16)
    assert classes.harmonic_mean_size == pytest.approx(1.0 / (0.1 + 0.5 + 0.1))
    assert classes.mean_size == pytest.approx(0.4 + 0.5 + 0.9)


@pytest.mark.parametrize("n", [1, 3, 8, 17])
def test_lognormal_classes_reproduce_the_truncated_harmonic_mean(n: int) -> None:
    """Each class's size is the harmonic mean of its bin, so s̄_H is that of the truncated distribution."""
    median, sigma = 2.0, 0.4
    classes = size_classes(lognormal=(median, sigma), n=n)
    inside = ndtr(LOGNORMAL_SPAN) - ndtr(-LOGNORMAL_SPAN)
    inverse_mean = np.exp(sigma**2 / 2) / median * (ndtr(LOGNORMAL_SPAN + sigma) - ndtr(-LOGNORMAL_SPAN + sigma)) / inside
    assert len(classes) == n
    assert classes.fractions.sum() == pytest.approx(1.0, abs=1e-15)
    assert classes.harmonic_mean_size == pytest.approx(1.0 / inverse_mean, rel=1e-13)
    # symmetric bins in ln s around the median: the fractions are symmetric too
    np.testing.assert_allclose(classes.fractions, classes.fractions[::-1], rtol=1e-12)
    assert np.all(np.diff(classes.sizes) > 0)


def test_uniform_classes_reproduce_the_logarithmic_mean() -> None:
    classes = size_classes(uniform=(1.0, 3.0), n=5)
    np.testing.assert_allclose(classes.fractions, 0.2, rtol=1e-14)
    assert classes.harmonic_mean_size == pytest.approx(2.0 / np.log(3.0), rel=1e-14)
    assert classes.mean_size == pytest.approx(2.0, rel=1e-2)  # harmonic bin sizes sit below the bin centres


def lognormal_sieve(n_sieves: int, sigma: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """A log-normal (median 1) sampled at ``n_sieves`` sizes over ±3σ, renormalised to run from 0 to 1."""
    sizes = np.exp(np.linspace(-LOGNORMAL_SPAN * sigma, LOGNORMAL_SPAN * sigma, n_sieves))
    passing = ndtr(np.log(sizes) / sigma)
    return sizes, (passing - passing[0]) / (passing[-1] - passing[0])


def test_sieve_classes_carry_equal_volumes_between_the_quantiles_of_the_curve() -> None:
    sizes, passing = lognormal_sieve(9)
    classes = size_classes(sieve=(sizes, passing), n=16)
    np.testing.assert_allclose(classes.fractions, 1 / 16, rtol=1e-14)
    assert classes.edges[0] == pytest.approx(sizes[0]) and classes.edges[-1] == pytest.approx(sizes[-1])
    # the edges are the quantiles k/16 of the curve read linearly in ln s
    np.testing.assert_allclose(np.interp(np.log(classes.edges), np.log(sizes), passing), np.arange(17) / 16, atol=1e-14)
    assert np.all((classes.sizes > classes.edges[:-1]) & (classes.sizes < classes.edges[1:]))
    # a finely sampled curve is the log-normal: its classes have the truncated log-normal's harmonic mean
    fine = size_classes(sieve=lognormal_sieve(2001), n=16)
    assert fine.harmonic_mean_size == pytest.approx(size_classes(lognormal=(1.0, 0.3), n=16).harmonic_mean_size, rel=1e-5)


def test_a_well_mixed_bed_gives_back_the_sieve_curve() -> None:
    sizes, passing = lognormal_sieve(7)
    classes = size_classes(sieve=(sizes, passing), n=8)
    field = perpetual_avalanche((8, 4))
    composition = MixtureComposition(
        field, classes, SegregationModel(),
        np.broadcast_to(classes.fractions, field.shape + (8,)).copy(), classes.fractions * field.grid.cell_area.sum(),
    )  # fmt: skip
    median = np.exp(np.interp(0.5, passing, np.log(sizes)))
    np.testing.assert_allclose(composition.size_quantile(0.5), median, rtol=1e-13)  # 0.5 is a bin edge
    local = composition.distribution_at(0.2, 0.05)
    np.testing.assert_allclose(local.quantile(np.array([0.25, 0.75])), np.exp(np.interp([0.25, 0.75], passing, np.log(sizes))), rtol=1e-13)
    np.testing.assert_allclose(local.passing(classes.edges), np.arange(9) / 8, atol=1e-15)
    np.testing.assert_allclose(np.sum(local.density() * np.diff(np.log(local.edges))), 1.0, rtol=1e-14)
    with pytest.raises(ValueError, match="is not in an active cell"):
        composition.distribution_at(0.6, 0.05)


def test_local_mean_sizes() -> None:
    phi = np.array([[0.5, 0.5], [1.0, 0.0]])
    np.testing.assert_allclose(mean_size(phi, [1.0, 3.0]), [2.0, 1.0])
    np.testing.assert_allclose(harmonic_mean_size(phi, [1.0, 3.0]), [1.5, 1.0])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(sizes=[1.0, -2.0], fractions=[0.5, 0.5]), "every size must be a finite number > 0"),
        (dict(sizes=[1.0, 2.0], fractions=[0.6, 0.6]), "fractions must sum to 1, got 1.2"),
        (dict(sizes=[1.0, 2.0], fractions=[1.5, -0.5]), "fractions must be finite and > 0"),
        (dict(sizes=[1.0, 2.0, 3.0], fractions=[0.5, 0.5]), "same length, got 3 sizes and 2 fractions"),
        (dict(sizes=[1.0, 1.0], fractions=[0.5, 0.5]), "sizes must be distinct"),
        (dict(sizes=[1.0, 2.0]), "explicit classes need both sizes and fractions"),
        (dict(lognormal=(1.0, 0.3)), "n \\(number of classes\\) must be a positive integer"),
        (dict(lognormal=(1.0, -0.3), n=4), "log-normal sigma must be a finite number > 0"),
        (dict(uniform=(3.0, 1.0), n=4), "needs low < high"),
        (dict(sizes=[1.0], fractions=[1.0], uniform=(1.0, 2.0), n=2), "give exactly one of"),
        (dict(sieve=([1.0, 2.0], [0.1, 1.0]), n=2), "passing fractions must run from 0"),
        (dict(sieve=([1.0, 2.0, 3.0], [0.0, 0.7, 0.6]), n=2), "non-decreasing"),
        (dict(sieve=([2.0, 1.0], [0.0, 1.0]), n=2), "strictly increasing"),
        (dict(sieve=([1.0], [1.0]), n=2), "two 1D sequences of the same length"),
    ],
)
def test_bad_distributions_are_rejected(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        size_classes(**kwargs)


def test_bad_solver_options_are_rejected() -> None:
    field = perpetual_avalanche((8, 4))
    with pytest.raises(ValueError, match="unknown diffusion 'fick'; choose one of 'class', 'common'"):
        steady_mixture(field, [1.0, 2.0], [0.5, 0.5], diffusion="fick", resolution="field")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="tau \\(correlation time\\) must be a finite number > 0"):
        steady_mixture(field, [1.0, 2.0], [0.5, 0.5], tau=0.0, resolution="field")
    with pytest.raises(ValueError, match="explicit sizes need their volume fractions"):
        steady_mixture(field, [1.0, 2.0], resolution="field")
    with pytest.raises(ValueError, match="give fractions only with explicit sizes"):
        steady_mixture(field, size_classes(uniform=(1.0, 2.0), n=2), [0.5, 0.5], resolution="field")
