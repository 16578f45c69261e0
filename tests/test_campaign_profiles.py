"""The campaign's single-column profiles (``validation/dem/campaign_predict.profiles``) stay finite where the bin beyond
the layer is empty in every frame: the shear rate of the end bin is then a one-sided difference (the faster
controlled-shear layer, geometry h, leaves the bin under its lid so), and the other bins keep centred differences."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "validation" / "dem"))
from campaign_predict import TRANSIENT, profiles  # noqa: E402


def _frames(empty_top: bool) -> dict[str, np.ndarray]:
    """Six bins of 1 cm, five frames after the transient, ū = 2 z² (1/s · m): the layer fills bins 0–4."""
    n_bins, n_frames = 6, 5
    edges = np.linspace(0.0, 0.06, n_bins + 1)
    z = 0.5 * (edges[1:] + edges[:-1])
    count = np.tile(np.array([40.0, 40.0, 38.0, 36.0, 30.0, 5.0]), (n_frames, 1))
    velocity = np.zeros((n_frames, n_bins, 2))
    velocity[:, :, 0] = 2.0 * z**2 / 0.01
    if empty_top:
        count[:, -1] = 0.0
        velocity[:, -1, :] = np.nan
    return {
        "times": TRANSIENT + 1.0 + np.arange(n_frames),
        "bin_count": count,
        "bin_velocity": velocity,
        "bin_kinetic_stress": np.ones((n_frames, n_bins, 3)),
        "bin_mass": count * 1e-4,
        "z_edges": edges,
    }


def test_an_empty_bin_beyond_the_layer_gives_a_one_sided_shear_rate() -> None:
    cell = {"areal_density": 1.0, "length": 0.1}
    sampled, empty = profiles(_frames(False), cell), profiles(_frames(True), cell)
    assert np.all(np.isfinite(empty["shear_rate"])) and empty["shear_rate"].size == 5
    # the interior and bottom bins are unchanged, the top bin is the backward difference of its own column
    assert np.allclose(empty["shear_rate"][:-1], sampled["shear_rate"][:-1], rtol=1e-12)
    u = 2.0 * (np.array([0.035, 0.045]) ** 2) / 0.01
    assert np.isclose(empty["shear_rate"][-1], (u[1] - u[0]) / 0.01, rtol=1e-12)
