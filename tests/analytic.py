"""Constants and checks shared by the tests.

The fields with exact steady states and the observed order are library code: :mod:`popbal.verification`.
"""

from __future__ import annotations

import numpy as np

from popbal import KineticStressSegregation

__all__ = ["LOWER", "ROUND_OFF", "check_column_estimates"]

#: The closure the exact states of the tests are written for (large grains towards lower kinetic
#: stress, ``û = −(1 − f)∇·K/c``); the default's sign is tested separately (test_closures).
LOWER = KineticStressSegregation("lower")

#: Round-off budget, relative to a field's largest value, for comparing floats computed on
#: different machines (stored files against values computed here): SIMD builds of exp, and
#: sums taken in another order, differ in the last few ulps, so never compare bit for bit.
ROUND_OFF = 64 * np.finfo(float).eps


def check_column_estimates(phi: np.ndarray, exact_cell_means: np.ndarray, z_edges: np.ndarray, estimates: list, label: str) -> None:
    """Each class's estimated L1 error of a column state (nz, N) within a factor of 3 of its true error.

    ``exact_cell_means`` (nz, N) are the cell averages of the exact state; both are normalised per class.
    """
    dz = np.diff(z_edges)
    for k, estimate in enumerate(estimates):
        density = phi[:, k] / np.sum(phi[:, k] * dz)
        exact = exact_cell_means[:, k] / np.sum(exact_cell_means[:, k] * dz)
        true = float(np.sum(np.abs(density - exact) * dz))
        print(f"\n{label}, class {k}: estimated L1 {estimate.l1:.2e}, true {true:.2e}, ratio {estimate.l1 / true:.2f}")
        assert true / 3 <= estimate.l1 <= 3 * true
