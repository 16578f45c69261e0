"""Closures: the stress scaling, segregation velocity sign, and parameter validation."""

from __future__ import annotations

import numpy as np
import pytest

from popbal import (
    HarmonicScaling,
    KineticStressSegregation,
    PowerLawScaling,
    SegregationModel,
    diffusivity,
    perpetual_avalanche,
    segregation_velocity,
    steady_intruder,
)
from popbal.verification import column_field


def test_harmonic_scaling_and_velocity_sign() -> None:
    assert HarmonicScaling()(2.0, 1.0) == 0.5
    # the default (the paper's text, as the DEM cell measures it): large grains (f < 1) move
    # up the kinetic-pressure gradient, small ones down it
    gradient = np.array([1.0])
    assert segregation_velocity(gradient, 2.0, 22.0)[0] < 0 < segregation_velocity(gradient, 0.5, 22.0)[0]
    assert segregation_velocity(gradient, 1.0, 22.0)[0] == 0.0
    assert diffusivity(np.array([2e-3]), 0.5, 1e-3)[0] == pytest.approx(1e-6)


def test_pluggable_scaling_changes_the_result() -> None:
    field = perpetual_avalanche((31, 6))
    paper = steady_intruder(field, 3.4, resolution="field", estimate_error=False).density
    flat = steady_intruder(field, 3.4, scaling=PowerLawScaling(0.0), resolution="field", estimate_error=False).density
    uniform = 1.0 / field.grid.integrate(np.ones(field.shape))
    assert np.abs(flat / uniform - 1).max() < 1e-12
    assert np.abs(paper / uniform - 1).max() > 1.0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"c": 0.0}, "c (drag rate) must be a finite number > 0"),
        ({"c": np.nan}, "c (drag rate) must be a finite number > 0"),
        ({"tau": -1e-3}, "tau (correlation time) must be a finite number > 0"),
        ({"closure": "fickian"}, "unknown closure 'fickian'; choose one of 'fick', 'ito'"),
    ],
)
def test_bad_parameters_are_named(kwargs, message) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        SegregationModel(**kwargs)


@pytest.mark.parametrize("ratio", [0.0, -2.0, np.inf])
def test_bad_size_ratio_is_named(ratio) -> None:
    with pytest.raises(ValueError, match="size_ratio must be"):
        steady_intruder(perpetual_avalanche((8, 4)), ratio)


def test_size_ratio_given_as_text_is_a_type_error() -> None:
    with pytest.raises(TypeError, match="size_ratio must be a number"):
        steady_intruder(perpetual_avalanche((8, 4)), "big")


def test_steady_intruder_rejects_non_fields() -> None:
    with pytest.raises(TypeError, match="field must be a popbal.KinematicField"):
        steady_intruder(np.zeros((4, 4)), 2.0)


@pytest.mark.parametrize("towards, large_go_up", [("lower", True), ("higher", False)])
def test_segregation_direction_is_explicit(towards: str, large_go_up: bool) -> None:
    """MODEL.md §2: in a column whose kinetic pressure falls with height, ``towards="lower"``
    sends large grains up; the literal reading (popbal's default since issue 12) sends them down."""
    field = column_field(lambda z: 5e-3 * np.exp(-z / 0.04), 40)
    closure = KineticStressSegregation(towards)
    density = steady_intruder(field, 3.0, tau=0.02, segregation=closure, resolution="field", estimate_error=False).density[0]
    centroid = float(np.sum(density * field.z) / np.sum(density))
    assert (centroid > 0.05) == large_go_up
    assert closure.name == f"kinetic_stress_towards_{towards}"


def test_unknown_segregation_direction_is_named() -> None:
    with pytest.raises(ValueError, match="unknown towards 'up'; choose one of 'lower', 'higher'"):
        KineticStressSegregation("up")
    with pytest.raises(TypeError, match="segregation must be a segregation closure"):
        SegregationModel(segregation="higher")
