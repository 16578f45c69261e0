"""VTU files: round trip of cell and corner data, the run metadata, legacy files and read errors."""

from __future__ import annotations

import numpy as np
import pytest
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader

import popbal
from popbal.fields.default import default_field_path
from popbal.io import load_field, read_grid_vtu, save_field, write_grid_vtu
from popbal.io.metadata import run_metadata
from popbal.io.vtk import decode_metadata, read_vtu_metadata


def test_cell_corner_data_and_metadata_round_trip(tmp_path, rng) -> None:
    grid = popbal.RectilinearGrid(np.array([0.0, 0.1, 0.3, 0.35]), np.array([0.0, 0.02, 0.05]))
    cells = {"density": rng.random(grid.shape), "phi_1": rng.random(grid.shape)}
    corners = {"stream_function": rng.random((4, 3))}
    metadata = run_metadata({"command": "test", "size_ratios": [3.4], "name": "ü"}, {"source": "unit test"})
    path = write_grid_vtu(tmp_path / "out.vtu", grid, cells, corners, metadata=metadata)
    x_edges, z_edges, read_cells, read_corners = read_grid_vtu(path)
    assert np.array_equal(x_edges, grid.x_edges) and np.array_equal(z_edges, grid.z_edges)
    assert all(np.array_equal(read_cells[name], cells[name]) for name in cells)
    assert np.array_equal(read_corners["stream_function"], corners["stream_function"])
    stored = read_vtu_metadata(path)
    assert stored["configuration"]["name"] == "ü" and stored["field"] == {"source": "unit test"}
    assert stored["versions"]["popbal"] == popbal.__version__
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.vtu"]  # no temporary left behind


def test_vtk_and_meshio_both_see_the_metadata_field_data(tmp_path) -> None:
    import meshio

    grid = popbal.RectilinearGrid.uniform((3, 2), 1.0, 1.0)
    path = write_grid_vtu(tmp_path / "plain.vtu", grid, {"density": np.ones(grid.shape)})
    reader = vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(path))
    reader.Update()
    array = reader.GetOutput().GetFieldData().GetArray("popbal_metadata")
    text = bytes(array.GetValue(i) for i in range(array.GetNumberOfTuples())).decode("utf-8")
    assert '"versions"' in text
    assert decode_metadata(meshio.read(path).field_data["popbal_metadata"])["versions"]["meshio"]


def test_saved_fields_still_round_trip(tmp_path) -> None:
    field = popbal.perpetual_avalanche((31, 6))
    again = load_field(save_field(field, tmp_path / "field.vtu"))
    # velocities come back through the corner stream function: equal to round-off
    assert np.allclose(again.ux_face, field.ux_face, rtol=0, atol=1e-15) and np.array_equal(again.Kxx, field.Kxx)


def edited_copy(source, target, name, change):
    """``source`` rewritten with cell array ``name`` changed by ``change(values)`` (None deletes it), as in ParaView."""
    x_edges, z_edges, cells, points = read_grid_vtu(source)
    if change is None:
        del cells[name]
    else:
        cells[name] = change(cells[name].copy())
    grid = popbal.RectilinearGrid(x_edges, z_edges)
    return write_grid_vtu(target, grid, cells, points, metadata=read_vtu_metadata(source))


@pytest.mark.parametrize(
    "name, source",
    [("u_x", "stream_function"), ("u_z", "stream_function"), ("kinetic_pressure", r"'K_xx' and 'K_zz'")],
)
def test_edited_derived_arrays_are_refused(tmp_path, name, source) -> None:
    saved = save_field(popbal.perpetual_avalanche((31, 6)), tmp_path / "field.vtu")

    def edit(values):
        values[12, 3] *= 1.5
        return values

    edited = edited_copy(saved, tmp_path / "edited.vtu", name, edit)
    message = rf"edited.vtu: the stored cell array '{name}' disagrees .*{source}.* cell \(12, 3\)"
    with pytest.raises(ValueError, match=message):
        load_field(edited)
    # without the derived array there is nothing to contradict
    load_field(edited_copy(saved, tmp_path / "without.vtu", name, None))


def test_files_written_by_meshio_still_read() -> None:
    x_edges, z_edges, cells, points = read_grid_vtu(default_field_path())
    assert (x_edges.size, z_edges.size) == (249, 51) and "K_xx" in cells and "stream_function" in points


def test_read_errors_name_the_file(tmp_path) -> None:
    bad = tmp_path / "bad.vtu"
    bad.write_text("<VTKFile garbage")
    with pytest.raises(ValueError, match="cannot read .*bad.vtu: Error parsing XML: .*line 1"):
        read_grid_vtu(bad)
    bad.write_text("<VTKFile type='PolyData'></VTKFile>")
    with pytest.raises(ValueError, match="cannot read .*bad.vtu: not a VTU file meshio can read"):
        read_grid_vtu(bad)
    with pytest.raises(FileNotFoundError, match="no VTU file"):
        read_grid_vtu(tmp_path / "none.vtu")
    grid = popbal.RectilinearGrid.uniform((3, 2), 1.0, 1.0)
    with pytest.raises(ValueError, match="cell data 'density' must have shape"):
        write_grid_vtu(tmp_path / "x.vtu", grid, {"density": np.ones((2, 3))})
