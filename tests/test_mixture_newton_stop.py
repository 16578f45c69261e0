"""Newton on the corrected mixture system does not stop on steps that positivity has shortened (issue 21).

A shortened step changes the state little but leaves the residual where it was. Judged on the change ratio
alone, the iteration started from a finer answer's cell averages took such a step for convergence: 4 classes on
50 × 40 stopped after 2 steps 1.0e-2 (L1) from the fixed point, against a tolerance of 1e-3. The contraction
factor now also takes the residual ratio (:func:`popbal.mixture.correction.newton_distance`).

The reference is the same grid's corrected state from the exponentially fitted start (full steps), solved to
a Picard tolerance of 1e-9 (its own estimate is asserted below 1e-8), so its distance from the fixed point is
negligible against the tolerance of 1e-3 checked. Round-off budget: Σφ = 1 and the inventories to 1e-12, the
Newton solves' own budget on ~1e3 cells (see test_mixture_steady); no float is compared bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

import popbal
from popbal.mixture import steady_mixture
from popbal.mixture.accuracy import class_density
from popbal.mixture.arguments import mixture_problem, model_of_call
from popbal.mixture.correction import corrected_newton, newton_distance
from popbal.mixture.newton import Iterate
from popbal.mixture.steady import DEFAULT_TOLERANCE, prolonged
from popbal.numerics.acceleration import fixed_point_distance
from popbal.statistics import l1_distance

ROUND_OFF = 1e-12
#: The error estimate's second solve stops at ten times the default Picard tolerance: this one.
TOLERANCE = 1e-3
REFERENCE_TOLERANCE = 1e-9


def test_a_shortened_step_is_not_taken_for_convergence() -> None:
    """A linear contraction by ρ₀ = 0.2 from an error of 5e-3: a full step (change 4e-3, residual ratio 0.2), then
    one shortened to θ = 1/8 (change θ (1 − ρ₀) 1e-3 = 1e-4, leaving 9e-4 of the error, residual ratio 0.9). The
    change ratio alone puts the state 2.6e-6 from the fixed point, below any tolerance in use; with the residual
    ratio the estimate is the true distance, 9e-4 (exact for a linear contraction, to round-off)."""
    changes, residuals = [4e-3, 1e-4], [1.0, 0.2, 0.18]
    assert fixed_point_distance(changes)[1] < 1e-5
    rho, distance = newton_distance(changes, residuals)
    assert rho == pytest.approx(0.9, rel=1e-12)
    assert distance == pytest.approx(9e-4, rel=1e-12)


def test_full_steps_are_judged_as_before() -> None:
    """Where the residual falls as fast as the changes (full Newton steps), the distance is the change ratio's."""
    changes, residuals = [1e-2, 2e-3, 4e-4], [1.0, 0.2, 0.04, 0.008]
    assert newton_distance(changes, residuals)[1] == pytest.approx(fixed_point_distance(changes)[1], rel=1e-12)
    assert newton_distance(changes[:1], residuals[:2])[1] == np.inf  # one step: the contraction is unknown


def test_newton_from_a_finer_answers_cell_averages_reaches_the_fixed_point() -> None:
    """4 log-normal classes (σ = 0.3) on 50 × 40 from the 100 × 80 answer's cell averages (the error estimate's
    second solve): the stopped state is within the tolerance of the tightly converged state in every class (the
    old criterion stopped 1.0e-2 away), its reported distance is not below the true one, and the invariants hold."""
    classes = popbal.size_classes(lognormal=(1.0, 0.3), n=4)
    field = popbal.perpetual_avalanche((50, 40))
    fine = steady_mixture(popbal.perpetual_avalanche((100, 80)), classes, estimate_error=False, resolution="field")
    reference = steady_mixture(field, classes, estimate_error=False, picard_tolerance=REFERENCE_TOLERANCE, resolution="field")
    assert reference.info["picard_error"] < 10.0 * REFERENCE_TOLERANCE
    geometry, _, _, newton = mixture_problem(field, classes, None, model_of_call(None))
    start = Iterate(newton.exchange.evaluate(geometry.from_grid(prolonged(fine, field))), np.zeros(len(classes)))
    iterate, report = corrected_newton(newton, start, residual_tolerance=DEFAULT_TOLERANCE, max_iterations=400, tolerance=TOLERANCE)
    phi = geometry.to_grid(iterate.phi)
    true = [l1_distance(field.grid, class_density(reference, k), phi[..., k] / field.grid.integrate(phi[..., k])) for k in range(4)]
    assert max(true) < TOLERANCE
    assert report.error >= max(true)
    assert np.abs(iterate.phi.sum(axis=0) - 1.0).max() < ROUND_OFF
    np.testing.assert_allclose(iterate.phi @ geometry.volume, newton.inventories, rtol=ROUND_OFF)
    assert iterate.phi.min() >= 0.0
