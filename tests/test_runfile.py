"""TOML run files: validation errors naming the key, --dry-run, and whole runs through `popbal run`."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

import popbal
import popbal.cli
from popbal.commands import figure2, run, show
from popbal.io.runfile import RunFileError, build_field, load_run_file
from popbal.io.state_storage import read_states
from popbal.io.vtk import read_grid_vtu, read_vtu_metadata
from popbal.io.xdmf import read_time_series
from popbal.piv.synthetic import write_synthetic_piv

STEADY = """
[field]
source = "analytic"
parameters = { u_b = 0.2 }

[grid]
shape = [31, 6]

[model]
c = 22.0
tau = 1e-3

[intruder]
size_ratios = [3.4, 1.2]

[output]
directory = "out"
"""


@pytest.fixture
def cli():
    """``popbal.cli.main``, after checking that its parser dispatches the commands these tests run."""
    parser = popbal.cli.build_parser()
    for argv, module in ((["figure2"], figure2), (["run", "x.toml"], run), (["show", "x.vtu"], show)):
        assert parser.parse_args(argv).run is module.run
    return popbal.cli.main


def write(tmp_path, text, name="run.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_valid_run_file(tmp_path) -> None:
    run_file = load_run_file(write(tmp_path, STEADY))
    assert run_file.intruder.size_ratios == [3.4, 1.2] and run_file.intruder.solver == "steady"
    assert run_file.model.closure == "fick" and run_file.output_directory == tmp_path / "out"
    field, report = build_field(run_file)
    assert field.shape == (31, 6) and field.metadata["parameters"]["u_b"] == 0.2 and report is None


@pytest.mark.parametrize(
    "edit, message",
    [
        (("size_ratios", "sizes_ratio"), "unknown key intruder.'sizes_ratio'; \\[intruder\\] knows"),
        (("c = 22.0", 'c = "fast"'), "model.c must be number, got 'fast'"),
        (("shape = [31, 6]", "shape = [31.5, 6]"), "grid.shape must be a list of integers"),
        (("tau = 1e-3", 'closure = "stratonovich"'), "model.closure must be one of 'fick', 'ito'"),
        (("[output]", "[outputs]"), "unknown section \\[outputs\\]"),
        (("u_b = 0.2", "u_belt = 0.2"), "unknown key field.parameters.'u_belt'"),
        (("c = 22.0", "c = -1.0"), "model.c and model.tau must be > 0"),
        (('source = "analytic"', 'source = "file"'), "field.path is needed for field.source = 'file'"),
        (("[intruder]\nsize_ratios = [3.4, 1.2]", ""), "give exactly one of \\[intruder\\] and \\[mixture\\]"),
        (("c = 22.0", "c = 22.0 oops"), "not valid TOML: .*line 10"),
    ],
    ids=[
        "unknown key",
        "wrong type",
        "list item type",
        "bad choice",
        "unknown section",
        "unknown parameter",
        "negative",
        "missing path",
        "no solve",
        "syntax",
    ],
)
def test_errors_name_the_key(tmp_path, edit, message) -> None:
    old, new = edit
    assert old in STEADY
    with pytest.raises(RunFileError, match=message):
        load_run_file(write(tmp_path, STEADY.replace(old, new)))


def test_mixture_run_file_solves_and_writes(tmp_path, cli) -> None:
    text = STEADY.replace("[intruder]\nsize_ratios = [3.4, 1.2]", "[mixture]\nsizes = [1.0, 2.0]\nfractions = [0.5, 0.5]")
    run_file = load_run_file(write(tmp_path, text))
    assert run_file.mixture.sizes == [1.0, 2.0] and run_file.intruder is None
    with pytest.raises(RunFileError, match="fractions must be ≥ 0 and sum to 1"):
        load_run_file(write(tmp_path, text.replace("[0.5, 0.5]", "[0.5, 0.6]"), "bad.toml"))
    assert cli(["run", str(write(tmp_path, text, "mix.toml"))]) == 0  # the 31 × 6 grid of STEADY
    summary = json.loads((run_file.output_directory / "summary.json").read_text())
    assert len(summary["classes"]) == 2 and summary["configuration"]["command"] == "run"


def test_mixture_run_file_uses_the_whole_model(tmp_path, cli) -> None:
    """A ``[mixture]`` run solves with the run file's closure, scaling and segregation law, not the defaults."""
    model = 'c = 22.0\ntau = 1e-3\nclosure = "ito"\nscaling_exponent = 0.5\nsegregation = "kinetic_stress_towards_lower"'
    text = STEADY.replace("c = 22.0\ntau = 1e-3", model).replace(
        "[intruder]\nsize_ratios = [3.4, 1.2]", "[mixture]\nsizes = [1.0, 2.0]\nfractions = [0.5, 0.5]"
    )
    assert cli(["run", str(write(tmp_path, text, "mix.toml"))]) == 0
    _, _, cells, _ = read_grid_vtu(tmp_path / "out" / "mixture.vtu")
    field = popbal.perpetual_avalanche((31, 6), u_b=0.2)
    common = dict(c=22.0, tau=1e-3, closure="ito")
    asked = popbal.steady_mixture(
        field,
        [1.0, 2.0],
        [0.5, 0.5],
        **common,
        scaling=popbal.PowerLawScaling(0.5),
        segregation=popbal.KineticStressSegregation("lower"),
    )
    # the default law on the grid the asked model's solve adapted
    default = popbal.steady_mixture(asked.field, [1.0, 2.0], [0.5, 0.5], **common, resolution="field")
    large = asked.select(1)
    # the run file's map is the API's under the same model, on the same adapted grid (both Newton-converged: 1e-6 of
    # the map's range covers the solver tolerance), and far from the default law's
    np.testing.assert_allclose(cells["phi_1"], large, rtol=0, atol=1e-6 * np.ptp(large))
    assert np.abs(default.select(1) - large).max() > 100 * 1e-6 * np.ptp(large)


def test_dry_run_validates_without_solving(tmp_path, cli, capsys) -> None:
    path = write(tmp_path, STEADY)
    assert cli(["run", str(path), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "valid" in out and "steady s/s̄ = 3.4, 1.2" in out
    assert not (tmp_path / "out").exists()
    bad = write(tmp_path, STEADY.replace("tau", "tua"), "bad.toml")
    with pytest.raises(SystemExit) as exit_info:
        cli(["run", str(bad), "--dry-run"])
    assert exit_info.value.code == 2 and "unknown key model.'tua'" in capsys.readouterr().err


def test_steady_run_with_figure2(tmp_path, cli) -> None:
    path = write(tmp_path, STEADY + "figure2 = true\n")
    assert cli(["run", str(path)]) == 0
    out = tmp_path / "out"
    summary = json.loads((out / "summary.json").read_text())
    assert [entry["size_ratio"] for entry in summary["sizes"]] == [3.4, 1.2]
    assert summary["configuration"]["intruder"]["size_ratios"] == [3.4, 1.2]
    assert summary["configuration"]["run_file"] == str(path)
    assert (out / "figure2_shear_rate.png").is_file() and (out / "steady.png").is_file()


def test_evolve_run_writes_xdmf_and_states(tmp_path, cli) -> None:
    text = STEADY.replace("size_ratios = [3.4, 1.2]", 'size_ratios = [2.1]\nsolver = "evolve"\nt_end = 1.0\ndt = 0.1\nn_snapshots = 3')
    assert cli(["run", str(write(tmp_path, text + "states = true\n"))]) == 0
    out = tmp_path / "out"
    series = read_time_series(out / "evolve_s2p1.xdmf")
    assert np.allclose(series.times, [0.0, 0.5, 1.0]) and series.cell_data["density"].shape == (3, 31, 6)
    assert series.metadata["configuration"]["intruder"]["solver"] == "evolve"
    states = read_states(out / "evolve_s2p1_states.h5")
    assert np.array_equal(states.states, series.cell_data["density"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["sizes"][0]["xdmf"] == "evolve_s2p1.xdmf" and summary["sizes"][0]["mass_error"] < 1e-12


def test_piv_run_file(tmp_path, cli) -> None:
    truth = write_synthetic_piv(tmp_path / "frames", 60, "openpiv", shape=(24, 8), rng=2)
    t = truth.transform
    text = f"""
    [field]
    source = "piv"
    path = "frames"
    format = "openpiv"
    min_samples = 10

    [field.transform]
    origin = [{t.origin[0]}, {t.origin[1]}]
    flip_y = true
    length_scale = {t.length_scale!r}
    velocity_scale = {t.velocity_scale!r}

    [intruder]
    size_ratios = [1.0]
    """
    run_file = load_run_file(write(tmp_path, text))
    assert run_file.field.transform.flip_y and run_file.resolve("frames") == tmp_path / "frames"
    assert cli(["run", str(tmp_path / "run.toml")]) == 0
    out = tmp_path / "popbal-run"
    metadata = read_vtu_metadata(out / "piv_ensemble.vtu")
    assert metadata["field"]["piv"]["n_frames"] == 60 and metadata["field"]["source"] == "piv"
    density = json.loads((out / "summary.json").read_text())["sizes"][0]
    assert density["peak_density"] == pytest.approx(density["min_density"], rel=1e-10)  # s = s̄ stays uniform
    with pytest.raises(RunFileError, match="field.format applies to field.source = 'piv' only"):
        load_run_file(write(tmp_path, STEADY.replace('source = "analytic"', 'source = "analytic"\nformat = "npz"')))
