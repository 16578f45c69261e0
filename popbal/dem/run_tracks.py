"""Intruder tracks of stored DEM runs: merging the runs' field ensembles, selecting one size's tracks, grouping by size."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from popbal.dem.field import merged_ensemble
from popbal.dem.storage import StoredRun
from popbal.errors import InputError


def merged_run(runs: Sequence[StoredRun]) -> StoredRun:
    """The first run with the field ensembles of all ``runs`` merged (first halves together, second halves together).

    Parameters
    ----------
    runs : sequence of StoredRun
        Runs of one cell that sampled the field; one run is returned as it is.

    Returns
    -------
    StoredRun
        ``runs[0]`` with the merged halves and the concatenated sample times (s).
    """
    if not runs:
        raise InputError("merged_run needs at least one run")
    if len(runs) == 1:
        return runs[0]
    if any(run.halves is None for run in runs):
        raise InputError("every run to merge must hold the field ensembles (halves)")
    halves = tuple(merged_ensemble(tuple(run.halves[k] for run in runs)) for k in range(2))
    return dataclasses.replace(runs[0], halves=halves, times=np.concatenate([run.times for run in runs]))


def size_tracks(runs: Sequence[StoredRun], size_ratio: float) -> list[np.ndarray]:
    """The tracks of the intruders of one size in each run, selected by their own size ratio.

    Parameters
    ----------
    runs : sequence of StoredRun
    size_ratio : float
        s/s̄ of the intruders to select (compared with ``numpy.isclose``).

    Returns
    -------
    list of ndarray, each (n_frames, n_selected, 2)
        Intruder centres, m, one array per run.
    """
    tracks = []
    for k, run in enumerate(runs):
        chosen = np.isclose(run.intruder_ratios, size_ratio)
        if not chosen.any():
            sizes = sorted(set(np.asarray(run.intruder_ratios).tolist()))
            raise InputError(f"run {k} has no intruders of s/s̄ = {size_ratio:g} (its sizes: {sizes})")
        tracks.append(run.intruder_positions[:, chosen])
    return tracks


def tracks_by_size(runs: Sequence[StoredRun], names: Sequence[str]) -> dict[float, list[tuple[str, np.ndarray]]]:
    """Every run's intruder tracks grouped by size ratio: s/s̄ → [(run name, tracks (n_frames, n, 2), m), ...].

    Parameters
    ----------
    runs : sequence of StoredRun
    names : sequence of str
        A name for each run (kept beside its tracks).
    """
    if len(names) != len(runs):
        raise InputError(f"{len(names)} names for {len(runs)} runs")
    tracks: dict[float, list[tuple[str, np.ndarray]]] = {}
    for name, run in zip(names, runs):
        for ratio in np.unique(run.intruder_ratios):
            tracks.setdefault(float(ratio), []).append((name, size_tracks([run], float(ratio))[0]))
    return tracks


def sample_interval(runs: Sequence[StoredRun]) -> float:
    """The time between frames shared by ``runs``, s (an error if they differ)."""
    intervals = {round(float(run.provenance["sample_interval"]), 12) for run in runs}
    if len(intervals) != 1:
        raise InputError(f"the runs have different sample intervals: {sorted(intervals)}")
    return intervals.pop()
