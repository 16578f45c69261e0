"""Every campaign geometry has a verdict column: its name (``campaign_predict.geometry_name``) is a key of the
verdict's headline metrics, and a chute tilted otherwise than d gets a column of its own (issue 19: the tilted
chute at 20°, geometry f, beside d at 21°); so does a controlled-shear layer under another lid's load (g beside c)
or sheared faster (h beside c)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "validation" / "dem"))
import verdict  # noqa: E402
from campaign import GEOMETRIES, MIXTURES, campaign_cell  # noqa: E402
from campaign_predict import CONTROLLED_LAYER, TILTED_CHUTE, geometry_name  # noqa: E402


@pytest.mark.parametrize("letter", sorted(set(GEOMETRIES) - set(MIXTURES)))
def test_every_intruder_geometry_has_a_verdict_column(letter: str) -> None:
    cell = campaign_cell(letter, seed=1)
    state_cell = {"geometry": cell.geometry, "tilt": getattr(cell, "tilt", 0.0), "pressure": cell.pressure, "speed": cell.speed}
    assert geometry_name(state_cell) in verdict.HEADLINE


def test_a_chute_of_another_tilt_is_a_column_of_its_own() -> None:
    d = geometry_name({"geometry": campaign_cell("d", seed=1).geometry, "tilt": GEOMETRIES["d"]["tilt"]})
    f = geometry_name({"geometry": campaign_cell("f", seed=1).geometry, "tilt": GEOMETRIES["f"]["tilt"]})
    assert d == TILTED_CHUTE and f == "tilted chute at 20°" and d != f


def test_a_controlled_layer_under_another_load_is_a_column_of_its_own() -> None:
    c, g = (geometry_name({"geometry": campaign_cell(k, seed=1).geometry, "pressure": GEOMETRIES[k]["pressure"]}) for k in "cg")
    assert c == CONTROLLED_LAYER and g == "controlled-shear gravity layer at 4 N/m" and c != g


def test_a_controlled_layer_sheared_faster_is_a_column_of_its_own() -> None:
    cells = [campaign_cell(k, seed=1) for k in "ch"]
    c, h = (geometry_name({"geometry": cell.geometry, "pressure": cell.pressure, "speed": cell.speed}) for cell in cells)
    assert c == CONTROLLED_LAYER and h == "controlled-shear gravity layer, walls at 2.7 m/s" and c != h
