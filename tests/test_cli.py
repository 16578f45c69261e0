"""The command line: outputs of ``popbal steady`` and ``popbal evolve``, and input errors."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

import popbal
from popbal import perpetual_avalanche
from popbal.cli import main
from popbal.io import read_grid_vtu, read_vtu_metadata
from popbal.io.run_folder import MANIFEST_NAME, read_manifest
from popbal.plotting import plot_density_panels


def test_steady_writes_figure_vtk_and_summary(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    assert main(["steady", "--grid", "62x12", "--ratio", "3.4,1.2", "--tau", "0.01", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert [entry["size_ratio"] for entry in summary["sizes"]] == [3.4, 1.2]
    for entry in summary["sizes"]:
        assert {"peak_x", "peak_z", "mass_within_3cm", "min_density", "residual", "solve_time_s"} <= set(entry)
        assert entry["residual"] < 1e-14 and entry["min_density"] >= 0
        x_edges, z_edges, cells, _ = read_grid_vtu(out / entry["vtk"])
        area = np.outer(np.diff(x_edges), np.diff(z_edges))
        assert np.sum(cells["density"] * area) == pytest.approx(1.0, abs=1e-12)
        assert entry["error_estimate"]["relative_std_x"] <= 0.02
        assert read_vtu_metadata(out / entry["vtk"])["error_estimate"] == entry["error_estimate"]
        native = out / entry["vtk"].replace(".vtu", "_solution_grid.vtu")
        x_edges, z_edges, cells, _ = read_grid_vtu(native)
        assert [x_edges.size - 1, z_edges.size - 1] == entry["solution_grid"]
        area = np.outer(np.diff(x_edges), np.diff(z_edges))
        assert np.sum(cells["density"] * area) == pytest.approx(1.0, abs=1e-12)
    assert (out / summary["figure"]).stat().st_size > 10_000
    assert summary["configuration"]["c"] == 22.0 and summary["field"]["source"] == "perpetual_avalanche"
    assert "numpy" in summary["versions"]
    printed = capsys.readouterr().out
    assert "centroid (x, z)" in printed and "L1 error ≈" in printed
    # the sizes go side by side, so the call's own wall time is printed beside each size's
    assert re.search(r"^2 sizes solved in [0-9.]+ s, up to [0-9]+ at a time", printed, flags=re.M)


def test_evolve_runs_from_uniform_start(tmp_path) -> None:
    out = tmp_path / "evolve"
    assert main(["evolve", "--grid", "31x6", "--t-end", "1", "--ratio", "2.1", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["sizes"][0]["mass_error"] < 1e-12
    assert summary["configuration"]["t_end"] == 1.0
    entry = summary["sizes"][0]
    # the command reports the API's estimate of the same run (deterministic: same machine, same arithmetic)
    expected = popbal.evolve_intruder(popbal.perpetual_avalanche((31, 6)), 2.1, 1.0).error_estimate.as_dict()
    assert entry["error_estimate"]["order"] == expected["order"] == 2.0
    for name in ("l1", "std_x", "std_z"):
        assert entry["error_estimate"][name] == pytest.approx(expected[name], rel=1e-9)
    assert read_vtu_metadata(out / entry["vtk"])["error_estimate"] == entry["error_estimate"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["steady", "--grid", "31x6", "--c", "-1"], "c (drag rate) must be a finite number > 0"),
        (["steady", "--grid", "31x6", "--tau", "0"], "tau (correlation time) must be a finite number > 0"),
        (["evolve", "--grid", "31x6", "--t-end", "-5"], "t_end must be a finite number > 0"),
    ],
)
def test_bad_values_exit_with_a_named_error(argv, message, capsys, tmp_path) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(argv + ["--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["steady", "--closure", "stratonovich"], "invalid choice: 'stratonovich'"),
        (["steady", "--ratio", "2,-1"], "size ratios must be > 0"),
        (["steady", "--grid", "62by12"], "grid must look like NXxNZ"),
        (["steady", "--colour", "red"], "unrecognized arguments: --colour"),
    ],
)
def test_bad_options_are_rejected_by_the_parser(argv, message, capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_evolve_records_the_step_it_used(tmp_path) -> None:
    # t_end = 1 s with --dt 0.3 s: four steps of 0.25 s, not three of 0.3 s and a stub
    out = tmp_path / "evolve"
    assert main(["evolve", "--grid", "8x4", "--t-end", "1", "--dt", "0.3", "--ratio", "2.1", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["configuration"]["dt"] == 0.25 and summary["configuration"]["dt_requested"] == 0.3
    assert summary["sizes"][0]["n_steps"] == 4


def test_a_rerun_replaces_every_file_of_the_earlier_run(tmp_path) -> None:
    out = tmp_path / "run"
    (tmp_path / "run").mkdir()
    (out / "notes.txt").write_text("mine")  # not written by popbal: left alone
    assert main(["steady", "--grid", "8x4", "--ratio", "2.1,1.2", "--resolution", "field", "--out", str(out)]) == 0
    first = read_manifest(out)
    assert main(["evolve", "--grid", "8x4", "--t-end", "0.5", "--ratio", "3.4", "--out", str(out)]) == 0
    second = read_manifest(out)
    assert second["run_id"] != first["run_id"]
    assert sorted(path.name for path in out.iterdir()) == sorted([*second["files"], MANIFEST_NAME, "notes.txt"])
    assert second["files"] == ["evolve.png", "evolve_s3p4.vtu", "summary.json"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["run_id"] == second["run_id"] == read_vtu_metadata(out / "evolve_s3p4.vtu")["run_id"]


def test_ctrl_c_keeps_the_earlier_run_and_says_so(tmp_path, capsys, monkeypatch) -> None:
    out = tmp_path / "run"
    assert main(["steady", "--grid", "8x4", "--ratio", "2.1", "--resolution", "field", "--out", str(out)]) == 0
    before = {path.name: path.read_bytes() for path in out.iterdir()}
    capsys.readouterr()

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("popbal.commands.evolve.evolve_intruder", interrupted)
    with pytest.raises(SystemExit) as exit_info:
        main(["evolve", "--grid", "8x4", "--ratio", "2.1", "--out", str(out)])
    err = capsys.readouterr().err
    assert exit_info.value.code == 130 and "Traceback" not in err and err.count("\n") == 1
    earlier = read_manifest(out)
    assert f"interrupted; {out} still holds the {len(earlier['files'])} files of the earlier run {earlier['run_id']}" in err
    assert {path.name: path.read_bytes() for path in out.iterdir()} == before  # no staging folder left either


def test_ctrl_c_in_a_new_folder_leaves_nothing(tmp_path, capsys, monkeypatch) -> None:
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("popbal.commands.steady.steady_intruder", interrupted)
    with pytest.raises(SystemExit) as exit_info:
        main(["steady", "--grid", "8x4", "--out", str(tmp_path / "new")])
    assert exit_info.value.code == 130
    assert "nothing of this run was written" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize("shape", [(1, 4), (4, 1)])
def test_figures_of_a_grid_one_cell_across_are_drawn_without_streamlines(shape, tmp_path) -> None:
    # matplotlib's streamplot needs two cells along each axis; the map alone is drawn
    grid = perpetual_avalanche(shape).grid
    density, velocity = np.ones(shape), (np.ones(shape), np.zeros(shape))
    picture = plot_density_panels(tmp_path / "tiny.png", grid, [density], ["one cell across"], [velocity])
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
