"""Intruder and mixture results share one base, one solve-info record and one writer."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import popbal
from popbal import perpetual_avalanche
from popbal.io.vtk import read_grid_vtu, read_vtu_metadata
from popbal.mixture import evolve_mixture, steady_mixture
from popbal.numerics.results import SegregationResult, SolveInfo


@pytest.fixture(scope="module")
def field() -> popbal.KinematicField:
    return perpetual_avalanche((31, 6))


@pytest.fixture(scope="module")
def results(field) -> dict[str, SegregationResult]:
    """One small result of each kind."""
    return {
        "steady": popbal.steady_intruder(field, [3.4, 1.2], resolution="field", scheme="exponential_fitting"),
        "evolve": popbal.evolve_intruder(field, 2.1, 1.0, dt=0.25, n_snapshots=3),
        "mixture": steady_mixture(field, [1.0, 2.0], [0.5, 0.5], scheme="exponential_fitting", resolution="field"),
        "mixture_evolution": evolve_mixture(
            field, [1.0, 2.0], [0.5, 0.5], t_end=1.0, dt=0.5, n_snapshots=2, estimate_error=False, resolution="field"
        ),
    }


def test_solve_info_types_the_common_entries_and_reads_as_a_mapping() -> None:
    info = SolveInfo.of({"method": "superlu", "factorisations": 3, "wall_time": 0.5, "dt": 0.1}, residual=1e-14, iterations=None)
    assert (info.method, info.factorisations, info.wall_time, info.residual, info.iterations) == ("superlu", 3, 0.5, 1e-14, None)
    assert info.extra == {"dt": 0.1}
    assert dict(info) == {"method": "superlu", "wall_time": 0.5, "factorisations": 3, "residual": 1e-14, "dt": 0.1}
    assert info["factorisations"] == 3
    assert "iterations" not in info and info.get("scheme") is None and len(info) == 5
    assert SolveInfo.of(info) == info and SolveInfo.of(None) == SolveInfo()
    with pytest.raises(dataclasses.FrozenInstanceError):
        info.method = "pardiso"  # type: ignore[misc]
    with pytest.raises(KeyError):
        info["missing"]
    with pytest.raises(TypeError, match="no typed entries"):
        SolveInfo.of({}, levels=[])


@pytest.mark.parametrize("kind", ["steady", "evolve", "mixture", "mixture_evolution"])
def test_every_result_has_the_same_names(results, field, kind: str) -> None:
    result = results[kind]
    assert isinstance(result, SegregationResult)
    assert result.field is field and result.model is result.params and isinstance(result.model, popbal.SegregationModel)
    n = {"steady": 2, "evolve": 1}.get(kind, 2)
    assert result.sizes.shape == (n,) and len(result.grids) == n
    assert isinstance(result.estimates, list) and len(result.estimates) in (0, n)
    assert isinstance(result.info, SolveInfo) and isinstance(result.info.scheme, str) and isinstance(result.info.method, str)
    assert "factorizations" not in result.info and "factorizations" not in result.info.extra
    np.testing.assert_array_equal(result.x, field.x)
    np.testing.assert_array_equal(result.z, field.z)


def test_the_former_names_keep_their_documented_shapes(results) -> None:
    steady, evolve, mixture = results["steady"], results["evolve"], results["mixture"]
    assert steady.sizes is steady.size_ratios and steady.density.shape == steady.field.shape + (2,)
    assert steady.error_estimate == steady.estimates and len(steady.estimates) == 2
    assert evolve.sizes.tolist() == [2.1] and evolve.estimates == [evolve.error_estimate] == evolve.snapshot_estimates[-1:]
    assert evolve.info.factorisations >= 1 and evolve.info.wall_time > 0 and evolve.info["n_steps"] == 4
    assert mixture.sizes.tolist() == [1.0, 2.0] and mixture.error_estimate == mixture.estimates and len(mixture.estimates) == 2
    assert mixture.info.iterations == mixture.iterations and mixture.info.residual == mixture.residual
    assert mixture.info.factorisations >= 1 and mixture.phi.shape == mixture.field.shape + (2,)
    assert results["mixture_evolution"].estimates == [] and results["mixture_evolution"].info["n_steps"] == 2


def test_every_result_writes_its_files(results, tmp_path) -> None:
    metadata = {"configuration": {"command": "test"}}
    summary = results["steady"].write(tmp_path / "steady", metadata, solution_grids=True)
    names = sorted(p.name for p in (tmp_path / "steady").iterdir())
    grids = ["steady_s1p2_solution_grid.vtu", "steady_s3p4_solution_grid.vtu"]
    assert names == sorted(["steady.png", "steady_s1p2.vtu", "steady_s3p4.vtu", "summary.json", *grids])
    assert [entry["size_ratio"] for entry in summary["sizes"]] == [3.4, 1.2]
    assert summary == json.loads((tmp_path / "steady" / "summary.json").read_text())
    assert read_vtu_metadata(tmp_path / "steady" / "steady_s3p4.vtu")["error_estimate"] == summary["sizes"][0]["error_estimate"]

    summary = results["evolve"].write(tmp_path / "evolve", metadata, extras=[{"note": "x"}])
    assert sorted(p.name for p in (tmp_path / "evolve").iterdir()) == ["evolve.png", "evolve_s2p1.vtu", "summary.json"]
    entry = summary["sizes"][0]
    assert entry["n_steps"] == 4 and entry["note"] == "x" and entry["mass_error"] < 1e-12
    assert entry["error_estimate"] == results["evolve"].error_estimate.as_dict()

    summary = results["mixture"].write(tmp_path / "mixture")  # default metadata: the field's provenance
    files = sorted(p.name for p in (tmp_path / "mixture").iterdir())
    assert files == ["mixture.vtu", "mixture_classes.png", "mixture_d10_d50_d90.png", "mixture_mean_size.png", "summary.json"]
    assert summary["solver"]["newton_iterations"] == results["mixture"].iterations and "iterations" not in summary["solver"]
    assert summary["solver"]["factorisations"] >= 1 and summary["field"]["source"] == "perpetual_avalanche"

    summary = results["mixture_evolution"].write(tmp_path / "evolution", metadata)
    assert summary["solver"]["n_steps"] == 2 and summary["solver"]["sum_error"] < 1e-12
    assert summary["files"]["classes_figure"] == "mixture_classes.png"


def test_written_files_read_back_as_the_result(results, tmp_path) -> None:
    """The VTU cell data and the summary of a written result are the result's own numbers."""
    steady = results["steady"]
    metadata = {"configuration": {"command": "test"}, "run_id": "r1"}
    summary = steady.write(tmp_path / "steady", metadata, stem="s", title="t")
    for k, entry in enumerate(summary["sizes"]):
        x_edges, z_edges, cells, _ = read_grid_vtu(tmp_path / "steady" / entry["vtk"])
        np.testing.assert_allclose(x_edges, steady.field.grid.x_edges, rtol=1e-12)
        np.testing.assert_allclose(z_edges, steady.field.grid.z_edges, rtol=1e-12)
        scale = steady.select(k).max()
        np.testing.assert_allclose(cells["density"], steady.select(k), rtol=0, atol=1e-12 * scale)
        np.testing.assert_array_equal(cells["mask"], steady.field.mask.astype(float))
        stored = read_vtu_metadata(tmp_path / "steady" / entry["vtk"])
        assert stored["run_id"] == "r1" and stored["size_ratio"] == entry["size_ratio"] and stored["versions"]["popbal"]
        assert entry["centroid_x"] == pytest.approx(steady.moments(k).centroid_x, rel=1e-12)
    assert summary["figure"] == "s.png" and (tmp_path / "steady" / "s.png").stat().st_size > 0
    assert json.loads((tmp_path / "steady" / "summary.json").read_text()) == summary

    mixture = results["mixture"]
    summary = mixture.write(tmp_path / "mixture", metadata)
    _, _, cells, _ = read_grid_vtu(tmp_path / "mixture" / summary["files"]["vtk"])
    for k in range(len(mixture.sizes)):
        np.testing.assert_allclose(cells[f"phi_{k}"], mixture.select(k), rtol=0, atol=1e-12)
    active = mixture.field.mask
    np.testing.assert_allclose(cells["d50"][active], mixture.size_quantile(0.5)[active], rtol=1e-12)
    assert read_vtu_metadata(tmp_path / "mixture" / "mixture.vtu")["error_estimate"] == summary["error_estimate"]
    assert [entry["inventory_m2"] for entry in summary["classes"]] == pytest.approx(mixture.inventories.tolist(), rel=1e-12)
    assert not list((tmp_path / "mixture").glob("*.part*"))  # every file renamed into place


def test_transient_runs_of_several_sizes_are_written_together(field, results, tmp_path) -> None:
    runs = [results["evolve"], popbal.evolve_intruder(field, 1.6, 0.5, dt=0.25, n_snapshots=2, estimate_error=False)]
    summary = popbal.IntruderEvolution.write_runs(runs, tmp_path, extras=[{"note": "a"}, {"note": "b"}])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["evolve.png", "evolve_s1p6.vtu", "evolve_s2p1.vtu", "summary.json"]
    assert [(entry["size_ratio"], entry["note"]) for entry in summary["sizes"]] == [(2.1, "a"), (1.6, "b")]
    assert "error_estimate" in summary["sizes"][0] and "error_estimate" not in summary["sizes"][1]
    _, _, cells, _ = read_grid_vtu(tmp_path / "evolve_s1p6.vtu")
    np.testing.assert_allclose(cells["density"], runs[1].density, rtol=0, atol=1e-12 * runs[1].density.max())


def test_write_refuses_what_it_cannot_write(results, tmp_path) -> None:
    with pytest.raises(TypeError, match="IntruderEvolution runs only"):
        popbal.IntruderEvolution.write_runs([results["steady"]], tmp_path)
    with pytest.raises(TypeError, match="IntruderEvolution runs only"):
        popbal.IntruderEvolution.write_runs([], tmp_path)
    with pytest.raises(TypeError, match="intruder results only"):
        results["mixture"].write(tmp_path, extras=[{}])
    with pytest.raises(TypeError, match="steady intruder results only"):
        results["evolve"].write(tmp_path, solution_grids=True)
    with pytest.raises(TypeError, match="one mapping per size"):
        results["steady"].write(tmp_path, extras=[{}])
    assert not any(tmp_path.iterdir())  # refused before anything was written
