"""Shared test fixtures: floating-point errors raise, and a seeded random generator."""

from __future__ import annotations

import os

# one BLAS thread: on 2 loaded cores, threaded OpenBLAS made the mixture's small dot
# products 1000× slower (measured 16 ms instead of 9 µs for 24 800 elements)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _raise_on_floating_point_errors():
    old = np.seterr(all="raise", under="ignore")
    yield
    np.seterr(**old)


@pytest.fixture
def rng() -> np.random.Generator:
    """Random generator with a fixed seed, so that tests are reproducible."""
    return np.random.default_rng(20170419)
