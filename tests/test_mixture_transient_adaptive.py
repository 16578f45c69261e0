"""Transient mixtures on adapted grids (``evolve_mixture(resolution="auto")``): exact conservation on the designed grid,
and a long run ends in the adapted steady state within that state's estimate.

Round-off budget: Σφ = 1 and the inventories to 1e-12 (the Newton solves' budget on ~1e3 cells, as in
test_mixture_transient); no bit-for-bit comparison of floats.
"""

from __future__ import annotations

import numpy as np
import pytest

import popbal
from popbal.errors import InputError
from popbal.mixture import MixtureEvolution, evolve_mixture, steady_mixture
from popbal.mixture.accuracy import class_density
from popbal.statistics import l1_distance

ROUND_OFF = 1e-12
SIZES, FRACTIONS, TAU = [1.0, 2.0], [0.5, 0.5], 0.02
LONG, STEP = 60.0, 0.5  # s: some twenty bulk turnovers of the 31 × 6 cell at τ = 0.02 s


@pytest.fixture(scope="module")
def field() -> popbal.KinematicField:
    return popbal.perpetual_avalanche((31, 6))


@pytest.fixture(scope="module")
def steady(field) -> popbal.MixtureState:
    return steady_mixture(field, SIZES, FRACTIONS, tau=TAU, resolution="auto")


@pytest.fixture(scope="module")
def long_run(field) -> MixtureEvolution:
    return evolve_mixture(field, SIZES, FRACTIONS, LONG, dt=STEP, tau=TAU, resolution="auto")


def test_runs_on_the_steady_design_and_conserves_exactly(field, steady, long_run) -> None:
    assert isinstance(long_run, MixtureEvolution)
    assert long_run.field.shape == steady.field.shape and long_run.field.shape != field.shape
    assert long_run.snapshots.shape[1:3] == steady.field.shape
    assert long_run.info["resolution"] == "auto" and long_run.info["data_shape"] == list(field.shape)
    worst = long_run.worst_over_time()
    assert worst["sum_error"] < ROUND_OFF and worst["max_inventory_error"] < ROUND_OFF and worst["min_fraction"] >= 0.0
    # the inventories are the data bed's: the adapted grid covers the same area
    area = field.grid.integrate(np.ones(field.shape))
    assert np.allclose(long_run.inventories, np.array(FRACTIONS) * area, rtol=ROUND_OFF)


def test_a_long_run_reaches_the_adapted_steady_state_within_its_estimate(steady, long_run) -> None:
    grid = steady.field.grid
    for k in range(len(SIZES)):
        distance = l1_distance(grid, class_density(steady, k), class_density(long_run, k))
        print(f"\nclass {k}: L1 distance {distance:.2e}, steady estimate {steady.estimates[k].l1:.2e}")
        assert distance < steady.estimates[k].l1
    assert len(long_run.estimates) == len(SIZES) and all(e.l1 > 0 for e in long_run.estimates)


def test_an_initial_state_is_remapped_conservatively_and_designed_for(field) -> None:
    """Mostly small grains on top, large below (against the segregated state): exact inventories on the adapted grid.

    (Fractions 0.9 / 0.1, not 1 / 0: from exact zeros on either side of a sharp front the implicit step's Newton
    iteration fails its positivity guard on grids of this fineness, on the field path as well.)
    """
    upper = (field.grid.z[None, :] > 0.5 * field.grid.z_edges[-1]) & np.ones(field.shape, dtype=bool)
    small = np.where(upper, 0.9, 0.1)
    initial = np.stack([small, 1.0 - small], axis=-1)
    run = evolve_mixture(field, SIZES, initial, 2.0, dt=STEP, tau=TAU, resolution="auto", estimate_error=False)
    inventories = np.einsum("ijk,ij->k", initial, field.grid.cell_area)
    assert np.allclose(run.inventories, inventories, rtol=ROUND_OFF)
    assert np.allclose(run.initial_inventories, inventories, rtol=ROUND_OFF)
    worst = run.worst_over_time()
    assert worst["sum_error"] < ROUND_OFF and worst["min_fraction"] >= 0.0
    assert "initial state" in run.info["design"]["from"]
    assert run.field.shape[1] >= run.info["design"]["steady_shape"][1]


def test_auto_is_the_default_and_takes_no_checkpoint(field, tmp_path) -> None:
    run = evolve_mixture(field, SIZES, FRACTIONS, 1.0, dt=STEP, tau=TAU, estimate_error=False)
    assert run.info["resolution"] == "auto" and run.field.shape == tuple(run.info["design"]["shape"])
    on_field = evolve_mixture(field, SIZES, FRACTIONS, 1.0, dt=STEP, tau=TAU, estimate_error=False, resolution="field")
    assert on_field.field.shape == field.shape and "resolution" not in on_field.info
    with pytest.raises(InputError, match="checkpoint"):
        evolve_mixture(field, SIZES, FRACTIONS, 1.0, tau=TAU, resolution="auto", checkpoint=tmp_path / "c.npz")
    with pytest.raises(InputError, match="resolution"):
        evolve_mixture(field, SIZES, FRACTIONS, 1.0, tau=TAU, resolution="fine")
