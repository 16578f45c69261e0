"""Streaming ensemble statistics against numpy on all samples at once."""

from __future__ import annotations

import numpy as np
import pytest

from popbal.piv import EnsembleAccumulator


def test_batched_moments_equal_the_two_pass_statistics(rng) -> None:
    n_cells = 7
    cells = rng.integers(0, n_cells - 1, 3000)  # the last cell never gets a sample
    cov = np.array([[2.0, 0.6], [0.6, 0.5]])
    samples = rng.multivariate_normal([3.0, -1.0], cov, cells.size) ** 3  # skewed, heavy-tailed
    accumulator = EnsembleAccumulator(n_cells)
    splits = np.sort(rng.choice(np.arange(1, cells.size), 39, replace=False))
    for batch in np.split(np.arange(cells.size), splits):
        accumulator.add(cells[batch], samples[batch, 0], samples[batch, 1])
    stats = accumulator.statistics()
    for c in range(n_cells - 1):
        u = samples[cells == c]
        n = len(u)
        d = u - u.mean(axis=0)
        K = np.cov(u.T)
        assert stats.count[c] == n
        # merging 40 batches reorders the sums: agreement to round-off of the moments
        assert np.allclose([stats.mean_x[c], stats.mean_z[c]], u.mean(axis=0), rtol=1e-12)
        assert np.allclose([stats.Kxx[c], stats.Kxz[c], stats.Kzz[c]], [K[0, 0], K[0, 1], K[1, 1]], rtol=1e-10)
        assert stats.se_mean_x[c] == pytest.approx(np.sqrt(K[0, 0] / n), rel=1e-10)
        m4 = np.mean(d[:, 0] ** 4)
        m22 = np.mean(d[:, 0] ** 2 * d[:, 1] ** 2)
        assert stats.se_Kxx[c] == pytest.approx(np.sqrt((m4 - np.mean(d[:, 0] ** 2) ** 2) / n), rel=1e-9)
        assert stats.se_Kxz[c] == pytest.approx(np.sqrt((m22 - np.mean(d[:, 0] * d[:, 1]) ** 2) / n), rel=1e-9)
    assert stats.count[-1] == 0 and np.isnan(stats.mean_x[-1]) and np.isnan(stats.Kxx[-1])


def test_one_sample_per_frame_and_cells_with_one_sample(rng) -> None:
    accumulator = EnsembleAccumulator(2)
    values = rng.normal(size=(50, 2))
    for ux, uz in values:
        accumulator.add(np.array([0]), np.array([ux]), np.array([uz]))
    accumulator.add(np.array([1]), np.array([5.0]), np.array([6.0]))
    stats = accumulator.statistics()
    assert stats.Kzz[0] == pytest.approx(np.var(values[:, 1], ddof=1), rel=1e-12)
    assert stats.mean_z[1] == 6.0 and np.isnan(stats.Kxx[1]) and np.isnan(stats.se_mean_x[1])
