"""XDMF/HDF5 time series: round trip, readers other than popbal's, metadata, atomic pair."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
import pyvista as pv

import popbal
from popbal.io.xdmf import read_time_series, write_time_series


@pytest.fixture
def series(tmp_path, rng):
    field = popbal.perpetual_avalanche((12, 4))
    times = np.array([0.0, 0.5, 2.0])
    density = rng.random((3,) + field.shape)
    path = write_time_series(
        tmp_path / "out" / "evolve.xdmf",
        field.grid,
        times,
        {"density": density, "phi_1": 1 - density},
        metadata={"configuration": {"t_end": 2.0}},
    )
    return path, field, times, density


def test_round_trip_with_metadata(series) -> None:
    path, field, times, density = series
    read = read_time_series(path)
    assert np.array_equal(read.times, times)
    assert np.array_equal(read.cell_data["density"], density) and np.allclose(read.cell_data["phi_1"], 1 - density)
    assert np.array_equal(read.grid.x_edges, field.grid.x_edges)
    assert read.metadata["configuration"] == {"t_end": 2.0} and "h5py" in read.metadata["versions"]
    with h5py.File(path.with_suffix(".h5")) as h5:
        assert json.loads(h5.attrs["popbal_metadata"]) == read.metadata
    assert sorted(p.name for p in path.parent.iterdir()) == ["evolve.h5", "evolve.xdmf"]


def test_vtk_xdmf_reader_steps_through_time(series) -> None:
    path, field, times, density = series
    reader = pv.XdmfReader(str(path))
    assert np.allclose(reader.time_values, times)
    reader.set_active_time_value(2.0)
    blocks = reader.read()
    stepped = next(block for block in blocks if block is not None and "density" in block.cell_data.keys())
    assert np.allclose(stepped.cell_data["density"], density[2].ravel())


def test_invalid_series_are_rejected(tmp_path) -> None:
    grid = popbal.RectilinearGrid.uniform((3, 2), 1.0, 1.0)
    with pytest.raises(ValueError, match="suffix .xdmf"):
        write_time_series(tmp_path / "a.h5", grid, [0.0], {"density": np.ones((1, 3, 2))})
    with pytest.raises(ValueError, match="increasing"):
        write_time_series(tmp_path / "a.xdmf", grid, [1.0, 0.0], {"density": np.ones((2, 3, 2))})
    with pytest.raises(ValueError, match="must have shape"):
        write_time_series(tmp_path / "a.xdmf", grid, [0.0], {"density": np.ones((3, 2))})
    (tmp_path / "broken.xdmf").write_text("<Xdmf")
    with pytest.raises(ValueError, match="cannot read the XDMF time series"):
        read_time_series(tmp_path / "broken.xdmf")
