"""The segregation model object: one description of the physics, taken by every entry point."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from analytic import LOWER

import popbal
from popbal import InputError, InputTypeError, KineticStressDiffusivity, SegregationModel, ShearRateDiffusivity
from popbal.verification import column_field

C, TAU = 22.0, 0.02
FIELD_GRID = {"resolution": "field", "scheme": "exponential_fitting", "estimate_error": False}


def wavy_pressure(z: np.ndarray) -> np.ndarray:
    """Kinetic pressure with several extrema along the column, m²/s²."""
    return 2e-3 * (1.5 + np.sin(40.0 * z))


@pytest.fixture(scope="module")
def field() -> popbal.KinematicField:
    return popbal.perpetual_avalanche((31, 6))


def test_model_validates_once_and_names_the_bad_field() -> None:
    with pytest.raises(InputError, match="tau"):
        SegregationModel(tau=-1.0)
    with pytest.raises(InputError, match="unknown closure 'stratonovich'"):
        SegregationModel(closure="stratonovich")
    with pytest.raises(InputTypeError, match="segregation must be a segregation closure"):
        SegregationModel(segregation="higher")
    with pytest.raises(InputTypeError, match="diffusivity must be a diffusivity law"):
        SegregationModel(diffusivity=lambda p, f, tau: tau * p)
    with pytest.raises(InputError, match="size_exponent must be ≥ 0"):
        KineticStressDiffusivity(size_exponent=-0.5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        SegregationModel().c = 5.0  # type: ignore[misc]


def test_model_and_keywords_together_are_refused(field) -> None:
    model = SegregationModel(c=10.0)
    calls = [
        lambda: popbal.steady_intruder(field, 2.0, tau=1e-3, model=model),
        lambda: popbal.evolve_intruder(field, 2.0, 1.0, c=10.0, model=model),
        lambda: popbal.IntruderPDE(field, 2.0, closure="ito", model=model),
        lambda: popbal.steady_mixture(field, [1.0, 2.0], [0.5, 0.5], c=10.0, model=model, resolution="field"),
        lambda: popbal.evolve_mixture(field, [1.0, 2.0], [0.5, 0.5], 1.0, diffusion="common", model=model, resolution="field"),
        lambda: popbal.MixturePDE(field, [1.0, 2.0], tau=1e-3, model=model),
        lambda: popbal.lagrangian_intruder(field, 2.0, n_markers=10, t_end=0.1, c=10.0, model=model),
        lambda: popbal.ftle(field, 2.0, T=0.1, segregation=LOWER, model=model),
        lambda: popbal.fit_drag_rate(field, 2.0, np.ones(field.shape), tau=1e-3, model=model),
    ]
    for call in calls:
        with pytest.raises(InputError, match="pass either model= or the model keywords"):
            call()
    with pytest.raises(InputTypeError, match="model must be a popbal.SegregationModel"):
        popbal.steady_intruder(field, 2.0, model={"c": 10.0})


def test_model_gives_the_keyword_form_and_not_the_default(field) -> None:
    model = SegregationModel(c=10.0, tau=5e-3, closure="ito", segregation=LOWER)
    by_model = popbal.steady_intruder(field, 2.1, model=model, **FIELD_GRID)
    by_keywords = popbal.steady_intruder(field, 2.1, c=10.0, tau=5e-3, closure="ito", segregation=LOWER, **FIELD_GRID)
    default = popbal.steady_intruder(field, 2.1, **FIELD_GRID)
    assert by_model.params == model
    # the same arithmetic on the same machine: equal to the LU's round-off
    np.testing.assert_allclose(by_model.density, by_keywords.density, rtol=1e-12, atol=1e-12 * by_model.density.max())
    assert np.abs(by_model.density - default.density).max() > 0.1 * default.density.max()


@pytest.mark.parametrize("exponent", [0.0, 0.24, 1.0])
def test_diffusivity_exponent_reaches_the_operator(exponent: float) -> None:
    """On a column at rest the discrete steady state is P_{i+1}/P_i = exp(v h / D_face), D = f^a τ p: exact."""
    column = column_field(wavy_pressure, 40)
    ratio = 2.0
    model = SegregationModel(c=C, tau=TAU, segregation=LOWER, diffusivity=KineticStressDiffusivity(size_exponent=exponent))
    density = popbal.steady_intruder(column, ratio, model=model, **FIELD_GRID).density[0]
    p = column.kinetic_pressure[0]
    f = 1.0 / ratio
    h = np.diff(column.z)
    velocity = -(1.0 - f) / C * np.diff(p) / h
    face_d = f**exponent * TAU * 0.5 * (p[1:] + p[:-1])
    # round-off: the LU solve loses a few digits across 40 cells and a density range up to e^30
    np.testing.assert_allclose(np.log(density[1:] / density[:-1]), velocity * h / face_d, rtol=0, atol=1e-10)


def test_mixture_diffusion_keyword_is_the_diffusivity_law(field) -> None:
    options = {"scheme": "exponential_fitting", "estimate_error": False, "resolution": "field"}
    common = popbal.steady_mixture(field, [1.0, 2.0], [0.5, 0.5], diffusion="common", **options)
    law = SegregationModel(diffusivity=KineticStressDiffusivity(size_exponent=0.0))
    by_model = popbal.steady_mixture(field, [1.0, 2.0], [0.5, 0.5], model=law, **options)
    assert common.params == by_model.params == law
    # both Newton-converged to a relative residual of 1e-13 from the same start
    np.testing.assert_allclose(common.phi, by_model.phi, rtol=0, atol=1e-10)
    with pytest.raises(InputError, match="mixtures take the diffusivity f τ p_k or τ p_k"):
        popbal.steady_mixture(
            field, [1.0, 2.0], [0.5, 0.5], model=SegregationModel(diffusivity=KineticStressDiffusivity(0.5)), resolution="field"
        )
    with pytest.raises(InputError, match="MixturePDE's compiled rate evaluates one term with the size factor 1 − f"):
        popbal.MixturePDE(field, [1.0, 2.0], model=SegregationModel(segregation=popbal.ShearGravitySegregation()))


def test_fit_returns_the_fitted_model(field) -> None:
    truth = SegregationModel(c=15.0, tau=5e-3, segregation=LOWER)
    observed = popbal.steady_intruder(field, [2.0, 3.4], model=truth, **FIELD_GRID).density
    base = dataclasses.replace(truth, c=22.0)
    fit = popbal.fit_drag_rate(
        field, [2.0, 3.4], observed, observed_kind="density", n_bootstrap=0, c_bounds=(5.0, 50.0), n_grid=9,
        resolution="field", model=base,
    )  # fmt: skip
    # noise-free data from the same solve: the fit recovers c to the refinement's tolerance (0.1 % in log c)
    assert fit.c == pytest.approx(15.0, rel=5e-3)
    assert fit.model == dataclasses.replace(base, c=fit.c)
    assert fit.to_dict()["model"]["segregation"] == LOWER.name


def test_markers_take_the_model_and_check_its_closure(field) -> None:
    model = SegregationModel(c=10.0, tau=0.01, segregation=LOWER)
    run = popbal.lagrangian_intruder(field, 2.0, n_markers=50, t_end=0.1, noise_scheme="consistent", model=model)
    assert run.params == model
    with pytest.raises(InputError, match="the 'paper' markers sample the 'ito' closure"):
        popbal.lagrangian_intruder(field, 2.0, n_markers=50, t_end=0.1, noise_scheme="paper", model=model)


def test_the_diffusivity_law_by_name_on_the_command_line_and_in_run_files(tmp_path) -> None:
    from popbal.cli import main
    from popbal.io.runfile import RunFileError, load_run_file

    out = tmp_path / "steady"
    argv = ["steady", "--grid", "31x6", "--ratio", "2", "--resolution", "field", "--tau", "0.01", "--out", str(out)]
    assert main([*argv, "--diffusivity", "shear_rate", "--diffusivity-coefficient", "0.108"]) == 0
    recorded = json.loads((out / "summary.json").read_text())["configuration"]
    assert recorded["diffusivity"] == "shear_rate_A0.108_f^0"
    text = '[field]\nsource = "analytic"\n[grid]\nshape = [31, 6]\n[model]\ndiffusivity = "shear_rate"\n[intruder]\nsize_ratios = [2.0]\n'
    (tmp_path / "run.toml").write_text(text)
    assert load_run_file(tmp_path / "run.toml").model.build().diffusivity == ShearRateDiffusivity()
    (tmp_path / "bad.toml").write_text(text.replace('"shear_rate"', '"granular_temperature"'))
    with pytest.raises(RunFileError, match="unknown diffusivity law 'granular_temperature'"):
        load_run_file(tmp_path / "bad.toml")
    with pytest.raises(InputError, match="takes no coefficient"):
        popbal.closures.diffusivity_law("kinetic_stress", coefficient=0.1)
