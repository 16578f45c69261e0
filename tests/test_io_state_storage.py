"""py-pde FileStorage of popbal states: as a tracker of IntruderPDE and from implicit runs."""

from __future__ import annotations

import numpy as np
import pde
import pytest

import popbal
from popbal.io.state_storage import read_states, state_storage, write_states


def test_storage_as_a_py_pde_tracker(tmp_path) -> None:
    field = popbal.perpetual_avalanche((20, 5))
    equation = popbal.IntruderPDE(field, 2.1)
    path = tmp_path / "states.h5"
    with state_storage(path, {"configuration": {"size_ratio": 2.1}}) as storage:
        equation.solve(
            equation.initial_state(),
            t_range=0.5,
            dt=0.5 * equation.max_stable_dt,
            solver="euler",
            backend="numpy",
            tracker=storage.tracker(0.1),
        )
    stored = read_states(path)
    assert stored.states.shape[1:] == field.shape and stored.times[0] == 0.0 and len(stored.times) >= 2
    area = field.grid.cell_area
    assert np.allclose([np.sum(state * area) for state in stored.states], 1.0, atol=1e-12)
    assert stored.metadata["configuration"] == {"size_ratio": 2.1} and "py-pde" in stored.metadata["versions"]
    with pde.FileStorage(path, write_mode="readonly") as storage:  # an ordinary py-pde storage
        assert isinstance(storage[-1], pde.ScalarField)


def test_evolution_snapshots_round_trip(tmp_path) -> None:
    field = popbal.perpetual_avalanche((16, 4))
    run = popbal.evolve_intruder(field, 3.4, t_end=1.0, dt=0.1, n_snapshots=3)
    path = write_states(tmp_path / "evolve.h5", field, run.times, run.densities, metadata={"configuration": {}})
    stored = read_states(path)
    assert np.array_equal(stored.times, run.times) and np.array_equal(stored.states, run.densities)


def test_failed_run_leaves_no_file(tmp_path) -> None:
    path = tmp_path / "states.h5"
    with pytest.raises(RuntimeError, match="solver failed"):
        with state_storage(path):
            raise RuntimeError("solver failed")
    assert list(tmp_path.iterdir()) == []


def test_read_errors(tmp_path) -> None:
    (tmp_path / "junk.h5").write_text("junk")
    with pytest.raises(ValueError, match="not an HDF5 file"):
        read_states(tmp_path / "junk.h5")
    with pytest.raises(FileNotFoundError):
        read_states(tmp_path / "none.h5")
    field = popbal.perpetual_avalanche((4, 3))
    with pytest.raises(ValueError, match="densities must have shape"):
        write_states(tmp_path / "x.h5", field, [0.0], np.ones((4, 3)))
