"""Sparse solver backends agree; unknown or missing backends are named."""

from __future__ import annotations

import numpy as np
import pytest

from popbal import perpetual_avalanche, steady_intruder
from popbal.solvers.backends import pardiso_available
from popbal.statistics import l1_distance


def test_unknown_solver_is_named() -> None:
    with pytest.raises(ValueError, match="unknown solver 'umfpack'"):
        steady_intruder(perpetual_avalanche((8, 4)), 2.0, solver="umfpack")


@pytest.mark.skipif(not pardiso_available(), reason="pypardiso is optional")
def test_pardiso_agrees_with_superlu() -> None:
    field = perpetual_avalanche((62, 12))
    superlu = steady_intruder(field, [4.9, 1.2]).density
    pardiso = steady_intruder(field, [4.9, 1.2], solver="pardiso").density
    for k in range(2):
        assert l1_distance(field.grid, superlu[..., k], pardiso[..., k]) < 1e-12
    assert pardiso.min() > -1e-12 * pardiso.max()  # PARDISO pivots: round-off negatives are possible
