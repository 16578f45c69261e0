"""The preconditioner's group width is a parameter of the Newton solve, narrower on the estimate's coarse member (issue 21).

Eight log-normal classes (σ = 0.3) are spaced about 0.215 apart in ln s: at the fine grid's width 0.45 they
group in threes (3 + 3 + 2), at the coarse member's 0.2 each class is factorised alone. The grouping changes
the preconditioner only, not the Newton update it helps GMRES to: solved to a relative tolerance of 1e-10, the
updates of either grouping agree to 1e-7 of the largest (measured 2e-10 on these 96 cells; the budget leaves
three decades for the bordered operator's condition number).
"""

from __future__ import annotations

import numpy as np

import popbal
import popbal.mixture.steady as steady
from popbal.mixture import size_classes, steady_mixture
from popbal.mixture.arguments import mixture_problem, model_of_call
from popbal.mixture.newton import PRECONDITIONER_WIDTH, MixtureNewton, size_groups

#: Relative agreement of two Newton updates each solved by GMRES to 1e-10.
UPDATE_AGREEMENT = 1e-7


def _sizes(groups: list) -> list[int]:
    return [len(range(8)[group]) if isinstance(group, slice) else group.size for group in groups]


def test_the_width_keyword_sets_the_preconditioner_groups_and_not_the_update() -> None:
    field = popbal.perpetual_avalanche((16, 6))
    classes = size_classes(lognormal=(1.0, 0.3), n=8)
    _, classes, phi, default = mixture_problem(field, classes, None, model_of_call(None))
    narrow = MixtureNewton(default.exchange, default.inventories, preconditioner_width=0.2)
    assert _sizes(default.groups) == [3, 3, 2] == _sizes(size_groups(classes.sizes, PRECONDITIONER_WIDTH))
    assert _sizes(narrow.groups) == [1] * 8
    # a perturbed state, so that the update is not zero
    phi = phi * (1.0 + 0.2 * np.sin(np.arange(phi.shape[1]))[None, :] * np.linspace(-1.0, 1.0, 8)[:, None])
    updates = []
    for newton in (default, narrow):
        state = newton.exchange.evaluate(phi)
        delta, multipliers, krylov = newton.update(state, state.residual, 1.0, 1e-10)
        assert krylov > 0 and newton.factorisations == 1
        updates.append(delta)
    scale = np.abs(updates[0]).max()
    assert scale > 0 and np.abs(updates[1] - updates[0]).max() < UPDATE_AGREEMENT * scale


def test_the_default_call_solves_its_coarse_member_with_the_coarse_width(monkeypatch) -> None:
    widths = []

    class Recording(MixtureNewton):
        def __init__(self, exchange, inventories, *, preconditioner_width=PRECONDITIONER_WIDTH):
            widths.append(preconditioner_width)
            super().__init__(exchange, inventories, preconditioner_width=preconditioner_width)

    monkeypatch.setattr(steady, "MixtureNewton", Recording)
    state = steady_mixture(popbal.perpetual_avalanche((31, 6)), [1.0, 2.0], [0.5, 0.5], resolution="field")
    assert state.info.extra["second_solve"]["iterations"] > 0
    # the field's own solve is built by mixture_problem (the fine width); the estimate's coarser grid by _second_solve
    assert widths == [steady.COARSE_PRECONDITIONER_WIDTH] and steady.COARSE_PRECONDITIONER_WIDTH < PRECONDITIONER_WIDTH
