"""Intruder histograms per resampling unit (a stretch of one track), for block-bootstrap intervals of histogram fits.

The units are those of :func:`popbal.dem.segregation.centred_velocities`: every track
cut into stretches of ``unit_duration`` seconds, so that a histogram fit and a direct
velocity fit can resample the same stretches of the same tracks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from popbal.checks import require_positive
from popbal.dem.intruders import intruder_histogram
from popbal.fields.grid import RectilinearGrid


@dataclass(frozen=True, eq=False)
class UnitHistograms:
    """Counts of one size's intruder centres on the active cells, per resampling unit.

    Attributes
    ----------
    counts : ndarray, shape (n_units, n_active)
        Frames in each active cell (the grid's mask, C order), per unit.
    group : ndarray of int, shape (n_units,)
        Run (seed) of each unit, 0, 1, ...
    """

    counts: np.ndarray
    group: np.ndarray

    @property
    def n_units(self) -> int:
        """Number of units."""
        return int(self.counts.shape[0])

    @property
    def n_runs(self) -> int:
        """Number of runs."""
        return int(self.group.max()) + 1

    def probabilities(self, weights: np.ndarray | None = None) -> np.ndarray:
        """Cell probabilities of all the units (or of the units weighted by ``weights``, shape (n_units,)), shape (n_active,)."""
        counts = self.counts.sum(axis=0) if weights is None else weights @ self.counts
        return counts / counts.sum()

    def run_probabilities(self, run: int) -> np.ndarray:
        """Cell probabilities of the units of one run, shape (n_active,)."""
        counts = self.counts[self.group == run].sum(axis=0)
        return counts / counts.sum()


def unit_histograms(
    grid: RectilinearGrid, tracks: Sequence[np.ndarray], size_ratio: float, interval: float, unit_duration: float
) -> UnitHistograms:
    """Histograms (:func:`popbal.dem.intruders.intruder_histogram`) of every ``unit_duration`` stretch of every track.

    Parameters
    ----------
    grid : RectilinearGrid
        The field's grid (its mask is the bed).
    tracks : sequence of ndarray, each (n_frames, n_intruders, 2)
        Intruder centres of one size, m, one array per run.
    size_ratio : float
        s/s̄ of the intruders.
    interval : float
        Time between frames, s.
    unit_duration : float
        Length of a unit, s (the last unit of a track may be shorter).
    """
    unit_frames = max(round(require_positive("unit_duration", unit_duration) / require_positive("interval", interval)), 1)
    counts, group = [], []
    for g, positions in enumerate(tracks):
        n_frames = positions.shape[0]
        for k in range(positions.shape[1]):
            for start in range(0, n_frames, unit_frames):
                part = positions[start : start + unit_frames, k : k + 1]
                counts.append(intruder_histogram(grid, part, size_ratio).counts[grid.mask])
                group.append(g)
    return UnitHistograms(np.array(counts, dtype=float), np.array(group))
