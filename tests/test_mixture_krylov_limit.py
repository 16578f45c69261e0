"""A pseudo-time step whose GMRES does not converge within its limit is retried at a shorter Δt (issue 21).

Where the scheme follows the iterate (the corrected iteration), GMRES of a finite step also gives up at a
restart where its rate cannot reach the tolerance within the limit (:func:`popbal.mixture.krylov.hopeless`);
a stagnant restarted GMRES and a convergent one check that rule here.

At τ = 1e-12 s on the default field (a 1 : 2 mixture) the corrected iteration's first step from Δt = 1e6 s spent
400 GMRES iterations at each of three pseudo-time steps, 5 s of a 12 s solve, before positivity rejected it:
the class-block preconditioner of the non-negative frozen scheme does not fit the Jacobian at so long a Δt.
A step of finite Δt now gets :data:`~popbal.mixture.newton.PSEUDO_STEP_KRYLOV_LIMIT` iterations; where GMRES
needs more, Δt is cut by :data:`~popbal.mixture.newton.KRYLOV_FAILURE_CUT` and the step retried.

The test makes GMRES fail on the first two solves, at Δt = 1e4 and 625 s (a Newton system that reports
non-convergence there, as from a rough start), and checks the retries and that the answer is the plain solve's.
Round-off budget: the two solves stop at a relative residual of 1e-12 on ~300 cells, so their fractions agree
to 1e-9; Σφ = 1 and the inventories to 1e-12.
"""

from __future__ import annotations

import numpy as np
import pytest

import popbal
from popbal.mixture.arguments import mixture_problem, model_of_call
from popbal.mixture.krylov import KrylovWorkspace, gmres
from popbal.mixture.newton import KRYLOV_FAILURE_CUT, MAX_KRYLOV_ITERATIONS, PSEUDO_STEP_KRYLOV_LIMIT, MixtureNewton, steady_newton

#: The test's GMRES "fails" on this many first solves.
FAILURES = 2
INITIAL_STEP = 1e4


class FailingAtLongSteps(MixtureNewton):
    """GMRES reported unconverged on the first :data:`FAILURES` solves; records the (1/Δt, limit) of every solve."""

    limits: list[tuple[float, int]]

    def update(self, state, equations, inverse_step, rtol, jacobian=None, max_krylov=MAX_KRYLOV_ITERATIONS, stop_when_stagnant=False):
        self.limits.append((inverse_step, max_krylov, stop_when_stagnant))
        result = super().update(state, equations, inverse_step, rtol, jacobian, max_krylov, stop_when_stagnant)
        if len(self.limits) <= FAILURES:
            self.converged = False
        return result


def _problem():
    field = popbal.perpetual_avalanche((24, 12))
    params = model_of_call(None, c=None, tau=None, diffusion=None, closure=None, scaling=None, segregation=None)
    return mixture_problem(field, [1.0, 2.0], [0.5, 0.5], params)


def test_a_step_whose_gmres_fails_is_retried_at_a_shorter_step_and_gives_the_same_state() -> None:
    geometry, _, phi, plain = _problem()
    failing = FailingAtLongSteps(plain.exchange, plain.inventories)
    failing.limits = []
    options = dict(initial_step=INITIAL_STEP, residual_tolerance=1e-12, max_iterations=200)
    reference, _ = steady_newton(plain, phi, **options)
    iterate, report = steady_newton(failing, phi, **options)
    # 1e4 → 625 → 39 s: two failures before the first step is taken
    assert report.krylov_failures == FAILURES and report.rejected >= FAILURES
    assert report.history[0]["dt"] == pytest.approx(INITIAL_STEP * KRYLOV_FAILURE_CUT**FAILURES, rel=1e-12)
    # finite steps get the short limit; a fixed scheme's GMRES runs it out (it is not stopped when stagnant)
    assert all(
        limit == (PSEUDO_STEP_KRYLOV_LIMIT if inverse > 0.0 else MAX_KRYLOV_ITERATIONS) and not stagnant
        for inverse, limit, stagnant in failing.limits
    )
    assert np.max(np.abs(iterate.phi - reference.phi)) < 1e-9
    assert np.max(np.abs(iterate.phi.sum(axis=0) - 1.0)) < 1e-12
    assert np.max(np.abs(iterate.phi @ geometry.volume / failing.inventories - 1.0)) < 1e-12
    assert iterate.phi.min() >= 0.0


class Unchanged:
    """A :class:`popbal.mixture.newton.Refresh` that leaves the scheme as it is."""

    converged = False

    def __call__(self, iterate):
        return iterate, iterate.state


def test_where_the_scheme_follows_the_iterate_a_stagnant_gmres_at_finite_steps_gives_up() -> None:
    _, _, phi, plain = _problem()
    recording = FailingAtLongSteps(plain.exchange, plain.inventories)
    recording.limits = []
    steady_newton(recording, phi, initial_step=INITIAL_STEP, residual_tolerance=1e-12, max_iterations=200, refresh=Unchanged())
    assert any(inverse == 0.0 for inverse, _, _ in recording.limits)
    assert all(stagnant == (inverse > 0.0) for inverse, _, stagnant in recording.limits)


def _shift(n: int):
    """The cyclic shift of n entries: restarted GMRES with fewer than n basis vectors makes no progress on it."""
    return lambda v: np.roll(v, 1)


def test_a_stagnant_gmres_gives_up_after_its_first_cycle_and_a_convergent_one_runs_on() -> None:
    rhs = np.zeros(50)
    rhs[0] = 1.0
    workspace = KrylovWorkspace(5)
    _, stagnant = gmres(_shift(50), rhs, np.zeros(50), 1e-6, 100, workspace, stop_when_stagnant=True)
    _, patient = gmres(_shift(50), rhs, np.zeros(50), 1e-6, 100, workspace)
    assert (stagnant.iterations, stagnant.converged) == (5, False)
    assert (patient.iterations, patient.converged) == (100, False)
    # a well-conditioned system converges across restarts: giving up early changes nothing there
    diagonal = np.linspace(1.0, 3.0, 50)
    (y1, r1), (y2, r2) = (
        gmres(lambda v: diagonal * v, np.ones(50), np.zeros(50), 1e-10, 100, workspace, stop_when_stagnant=flag) for flag in (True, False)
    )
    assert r1.converged and r2.converged and r1.iterations == r2.iterations > 5
    assert np.max(np.abs(diagonal * y1 - 1.0)) <= 1e-10 * np.sqrt(50)
