"""``popbal mixture``: outputs of steady and transient runs, and input errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

import popbal.cli
from popbal.commands import mixture
from popbal.io import read_grid_vtu
from popbal.io.vtk import read_vtu_metadata
from popbal.mixture.correction import PICARD_TOLERANCE


def test_mixture_is_a_command_of_popbal(capsys) -> None:
    with pytest.raises(SystemExit):
        popbal.cli.main(["--help"])
    assert "mixture" in capsys.readouterr().out
    args = popbal.cli.build_parser().parse_args(["mixture", "--sizes", "1,2", "--fractions", "0.5,0.5"])
    assert args.run is mixture.run and args.sizes == [1.0, 2.0]


def test_steady_mixture_writes_maps_vtk_and_summary(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    argv = ["mixture", "--sizes", "1,2", "--fractions", "0.5,0.5", "--grid", "62x12", "--out", str(out)]
    assert popbal.cli.main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert [entry["size"] for entry in summary["classes"]] == [1.0, 2.0]
    assert summary["max_inventory_error"] < 1e-12 and summary["sum_error"] < 1e-12 and summary["min_fraction"] > 0
    assert summary["solver"]["residual"] < 1e-13 and summary["solver"]["newton_iterations"] > 0
    assert summary["configuration"]["diffusion"] == "class" and "numpy" in summary["versions"]
    assert summary["solver"]["scheme"] == "corrected" and summary["solver"]["picard_error"] < 1e-4
    estimates = summary["error_estimate"]
    assert len(estimates) == 2 and all(0 < e["l1"] < 2 and e["order"] == 2.0 for e in estimates)
    assert read_vtu_metadata(out / summary["files"]["vtk"])["error_estimate"] == estimates
    x_edges, z_edges, cells, _ = read_grid_vtu(out / summary["files"]["vtk"])
    assert {"phi_0", "phi_1", "mean_size", "harmonic_mean_size", "d10", "d50", "d90"} <= set(cells)
    assert np.all(cells["d10"] <= cells["d50"]) and np.all(cells["d50"] <= cells["d90"])
    area = np.outer(np.diff(x_edges), np.diff(z_edges))
    assert np.sum(cells["phi_1"] * area) == pytest.approx(0.5 * area.sum(), rel=1e-12)
    np.testing.assert_allclose(cells["mean_size"], cells["phi_0"] + 2 * cells["phi_1"], rtol=1e-14)
    for name in ("mean_size_figure", "quantiles_figure", "classes_figure"):
        assert (out / summary["files"][name]).stat().st_size > 10_000
    printed = capsys.readouterr()
    assert "2 classes (explicit), steady state" in printed.out and "local d50" in printed.out
    assert "the field's 62 × 12 refined" in printed.out and summary["configuration"]["resolution"] == "auto"
    assert list(x_edges.shape) != [63] and summary["solver"]["data_shape"] == [62, 12]  # the answer is on the refined grid
    assert printed.out.count("estimated error L1") == 2
    assert "Newton step 1: residual" in printed.err and "GMRES iterations" in printed.err
    assert not (out / mixture.CHECKPOINT_NAME).exists()


def test_sieve_curve_run_with_another_closure(tmp_path, capsys) -> None:
    curve = tmp_path / "sieve.csv"
    curve.write_text("size,passing\n0.5,0\n0.8,0.2\n1.0,0.5\n1.6,0.9\n2.5,1\n")
    out = tmp_path / "sieve"
    argv = ["mixture", "--sieve", str(curve), "--classes", "6", "--closure", "ito", "--scaling-exponent", "0.8",
            "--segregation", "kinetic_stress_towards_lower", "--grid", "31x6", "--out", str(out)]  # fmt: skip
    assert popbal.cli.main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["classes"]) == 6 and summary["configuration"]["closure"] == "ito"
    np.testing.assert_allclose([entry["bed_fraction"] for entry in summary["classes"]], 1 / 6, rtol=1e-12)
    assert summary["configuration"]["scaling"] == "PowerLawScaling(exponent=0.8)"
    assert summary["max_inventory_error"] < 1e-12 and 0.5 < summary["d50_range"][0] < summary["d50_range"][1] < 2.5


def test_an_interrupted_steady_run_restarts_from_its_last_state(tmp_path, capsys) -> None:
    from popbal import perpetual_avalanche
    from popbal.mixture import ConvergenceError, size_classes, steady_mixture

    out = tmp_path / "long"
    out.mkdir()
    with pytest.raises(ConvergenceError):
        steady_mixture(
            perpetual_avalanche((62, 12)), size_classes([1.0, 2.0], [0.5, 0.5]), max_iterations=3,
            checkpoint=out / mixture.CHECKPOINT_NAME,
            resolution="field",
        )  # fmt: skip
    argv = ["mixture", "--sizes", "1,2", "--fractions", "0.5,0.5", "--grid", "62x12", "--resolution", "field", "--out", str(out)]
    with pytest.raises(SystemExit) as exit_info:  # adapted grids are not restartable: said, not ignored
        popbal.cli.main([*argv[:-4], "--out", str(out), "--restart"])
    assert exit_info.value.code == 2 and "add --resolution field" in capsys.readouterr().err
    assert popbal.cli.main([*argv, "--restart"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["solver"]["resumed_from_step"] == 3 and summary["solver"]["residual"] < 1e-13
    assert "resumed from step 3" in capsys.readouterr().out
    fresh = tmp_path / "fresh"
    assert popbal.cli.main([*argv[:-1], str(fresh)]) == 0
    phi_restarted = read_grid_vtu(out / "mixture.vtu")[2]["phi_1"]
    phi_fresh = read_grid_vtu(fresh / "mixture.vtu")[2]["phi_1"]
    # the two runs reach the corrected fixed point by different paths: each is within PICARD_TOLERANCE of it (L1)
    assert np.abs(phi_restarted - phi_fresh).sum() / phi_fresh.sum() < 2 * PICARD_TOLERANCE
    steady_mixture(
        perpetual_avalanche((62, 12)), size_classes([1.0, 2.0], [0.5, 0.5]), max_iterations=3,
        checkpoint=out / mixture.CHECKPOINT_NAME, residual_tolerance=1e-3,
        resolution="field",
    )  # fmt: skip
    with pytest.raises(SystemExit) as exit_info:
        popbal.cli.main([*argv, "--restart", "--tau", "2e-3"])
    assert exit_info.value.code == 2
    assert "was written for another problem (differs in: model, residual_tolerance)" in capsys.readouterr().err


def test_transient_lognormal_mixture(tmp_path, capsys) -> None:
    out = tmp_path / "evolve"
    argv = ["mixture", "--lognormal", "1,0.3,4", "--grid", "31x6", "--t-end", "2", "--dt", "0.5", "--out", str(out)]
    assert popbal.cli.main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["classes"]) == 4
    assert summary["solver"]["n_steps"] == 4 and summary["solver"]["sum_error"] < 1e-12
    assert "evolve mixture (implicit)" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--sizes", "1,2"], "--sizes needs --fractions"),
        (["--sizes", "1,2", "--fractions", "0.7,0.7"], "fractions must sum to 1, got 1.4"),
        (["--sizes", "1,-2", "--fractions", "0.5,0.5"], "every size must be a finite number > 0"),
        (["--lognormal", "1,0.3,4", "--fractions", "1"], "--fractions applies only to --sizes"),
        (["--lognormal", "1,0.3"], "expected A,B,N with N a positive integer"),
        (["--sizes", "1,2", "--fractions", "0.5,0.5", "--diffusion", "fick"], "invalid choice: 'fick'"),
        (["--uniform", "2,1,3"], "needs low < high"),
        (["--lognormal", "1,0.3,4", "--classes", "4"], "--sieve and --classes go together"),
        (["--sizes", "1,2", "--fractions", "0.5,0.5", "--diffusivity-exponent", "0.5"], "mixtures take the diffusivity"),
        (
            ["--sizes", "1,2", "--fractions", "0.5,0.5", "--diffusion", "common", "--diffusivity-exponent", "0.5"],
            "give either --diffusion common or --diffusivity-exponent",
        ),
    ],
)
def test_bad_mixture_arguments_exit_with_a_named_error(argv, message, capsys, tmp_path) -> None:
    with pytest.raises(SystemExit) as exit_info:
        popbal.cli.main(["mixture", *argv, "--grid", "8x4", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
