"""The bidisperse mixture run of the campaign (geometry e): its segregation from the well-mixed release, measured and predicted.

The run (``validation/dem/campaign.py e``) is b's sheared gravity layer with a bulk of small (s̄) and
large (2 s̄) disks, 50:50 by area, well mixed at t = 0 and no intruders. Read-only on the run
directory (``popbal.dem.shear_run.gather``: the frames up to the latest checkpoint, so a run in
progress gives a partial reduction, which the report says).

**Measured.** Per frame and 1-s̄ bin the disk area of each kind, each disk split over the bins it
covers, so the large grains' area fraction φ_l(z, t) = large / (small + large); its means over
:data:`WINDOW`-second windows; the large grains' centroid relative to the bulk's,
δ(t) = (z̄_large − z̄_all) / gap (0 when mixed; the bulk's own centroid moves while the layer
settles and dilates, the difference does not), smoothed over :data:`SMOOTH` s; its steady value δ∞
(the mean over the steady part, the last :data:`STEADY_FRACTION` of the flow) and the rise time
t½, the first time after :data:`SETTLE` at which the smoothed δ reaches δ∞ / 2; the steady profile φ_l(z) and the large grains'
steady centroid z̄_large / gap. Intervals: 95 % over :data:`REPLICATES` resamples of the steady
part's blocks (:data:`BLOCK` s; 10 s blocks when the steady part holds fewer than 3 of them, then
said). The rise time's interval is that of δ∞ carried to t½ (the times at which the smoothed δ
reaches half of each replicate's δ∞): the single transient of one seed is not resampled.

**Predicted.** Each law of ``closure_fits.json`` that ``campaign_predict.py`` predicts in the walled
cells (``campaign_predict.PREDICTED``: the kinetic-stress law both ways, shear–gravity, TAG along −ĝ
and along −∇p, and buoyancy plus the kinetic-stress or the kinematic term), with its models
(``campaign_predict.law_model``), at the coefficients fitted on the disk-belt cell, GT2 and the chute
(nothing fitted here), and no segregation. The field is the run's own single
column (``campaign_predict.column``: the DEM's mean kinetic stress, solid fraction and |dū/dz| over
the frames after ``campaign_predict``'s 10 s transient, or after :data:`SETTLE` s in a run shorter
than twice that), up to the top wall's surface. Two classes, s̄ and 2 s̄, 50:50, start well mixed:
``popbal.evolve_mixture`` over the run's duration (steps :data:`STAGES`), ``popbal.steady_mixture``
for the steady state. Diffusivity as in ``campaign_predict.py``: ``D = τ tr K / 2``
(``KineticStressDiffusivity(size_exponent=0)``), one τ for both classes, the mean of the two kinds'
τ_k = D_k / ⟨tr K/2⟩ with D_k from the vertical mean-squared displacement of
:data:`~popbal.dem.shear.TRACERS` tracked grains of each kind (lags of ``campaign_predict.MSD_LAGS``)
and ⟨tr K/2⟩ over the heights they visit. The gravity laws' s̄ is the bed's harmonic mean diameter
(4/3 s̄ for 50:50 of s̄ and 2 s̄), TAG's pressure the lid's load plus the lithostatic weight
(``campaign_predict.lid_pressure``).

Metrics per law: L1 distance of the steady profile from the DEM's, (1/H) ∫ |φ_l,model − φ_l,DEM| dz;
the miss of the steady large-grain centroid z̄_large / gap; the rise time t½ and its miss; the mean
over the windows of the transient profiles' L1 distance. Intervals as in ``campaign_predict.py``:
per DEM replicate the hull over the law at its fitted coefficients and at the corners of their
95 % intervals (``campaign_predict.coefficient_variants``), bias-corrected (``campaign_predict.hull_interval``); the transient L1 has
only the coefficient hull. Each record of ``predictions_out_of_sample`` carries that hull per
replicate (``replicate_hull``, :data:`REPLICATES` of them in every run), which ``verdict.py`` averages
index-wise over the seeds of the geometry.

Run: ``python validation/dem/campaign_mixture.py e_seed1`` (minutes: about 30 evolutions); writes
``validation/results/dem_mixture_<run>.{md,json,png}``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # validation/: the shared provenance record
sys.path.insert(0, str(Path(__file__).resolve().parent))  # the campaign's reductions
from campaign_predict import (  # noqa: E402
    FITS,
    MSD_LAGS,
    PREDICTED,
    RESULTS,
    coefficient_variants,
    column,
    hull_interval,
    hull_replicates,
    law_model,
    lid_pressure,
    measured_diffusivity,
)
from campaign_reduce import BLOCK, RUNS, TRANSIENT  # noqa: E402
from provenance import provenance, with_provenance_line  # noqa: E402

import popbal  # noqa: E402
from popbal.dem.shear import COUETTE, TRACERS  # noqa: E402
from popbal.dem.shear_run import gather  # noqa: E402
from popbal.errors import ConvergenceError  # noqa: E402
from popbal.io.atomic import write_text_atomic  # noqa: E402

#: Window of the transient profiles, and the smoothing of δ(t), s.
WINDOW, SMOOTH = 5.0, 1.0
#: Flow time after which the layer has settled from the loose lattice, s (the field of a short run).
SETTLE = 2.0
#: Share of the flow at its end taken as the steady part.
STEADY_FRACTION = 0.5
#: Block resamples of the steady part.
REPLICATES = 400
#: Evolution stages: (end time s, step s, snapshot interval s); the last stage ends at the run's duration.
STAGES = ((10.0, 0.02, 0.1), (math.inf, 0.2, 1.0))
#: The laws predicted: those of campaign_predict in the walled cells (single laws and the sums of buoyancy and a second term).
LAWS = PREDICTED
#: The verdict's name of this run's geometry.
PREDICTED_NAME = "sheared gravity layer, bidisperse mixture"
NONE = "none (uniform density)"
#: The metrics of the verdict's records: (name, key of the row).
METRICS = (
    ("steady φ_large profile: L1 distance", "steady_l1"),
    ("steady large-grain centroid / gap: miss", "steady_centroid_miss"),
    ("rise time t½ (model − DEM), s", "half_time_miss"),
    ("transient φ_large profiles: mean L1 distance (coefficient hull only)", "transient_l1"),
)


def block_draws(times: np.ndarray, block: float, rng: np.random.Generator) -> list[np.ndarray]:
    """Frame indices of :data:`REPLICATES` resamples of the ``block``-second blocks of ``times``."""
    blocks = np.floor((times - times[0]) / block).astype(int)
    members = [np.flatnonzero(blocks == b) for b in np.unique(blocks)]
    return [np.concatenate([members[i] for i in rng.integers(0, len(members), len(members))]) for _ in range(REPLICATES)]


def smoothed(times: np.ndarray, values: np.ndarray, width: float) -> np.ndarray:
    """Running mean of ``values`` over ``width`` seconds of evenly spaced ``times`` (shorter at the ends)."""
    n = max(int(round(width / float(np.median(np.diff(times))))), 1)
    kernel = np.ones(n)
    return np.convolve(values, kernel, "same") / np.convolve(np.ones_like(values), kernel, "same")


def half_time(times: np.ndarray, delta: np.ndarray, final: float) -> float:
    """First time at which ``delta`` reaches ``final / 2`` (linear between samples), s; NaN if it never does."""
    if not math.isfinite(final) or final == 0:
        return math.nan
    reached = np.flatnonzero(delta / final >= 0.5)
    if reached.size == 0:
        return math.nan
    i = int(reached[0])
    if i == 0:
        return float(times[0])
    a, b = delta[i - 1] / final - 0.5, delta[i] / final - 0.5
    return float(times[i - 1] + (times[i] - times[i - 1]) * (-a) / (b - a))


def measured(arrays: dict[str, np.ndarray], cell: dict) -> dict:
    """The DEM's φ_l(z, t), δ(t), steady profile and centroid, rise time, kinematic column and diffusivities."""
    times = arrays["times"]
    duration = float(times[-1])
    small, large = arrays["bin_small_area"].astype(float), arrays["bin_large_area"].astype(float)
    total = small + large
    settled = times > SETTLE
    gap = float(np.nanmean(arrays["gap"][settled]))
    edges = arrays["z_edges"]
    centres = 0.5 * (edges[1:] + edges[:-1])
    # the column: bins below the top wall's surface (z = gap + s̄/2) holding more than half the fullest bin's area
    top = gap + 0.5 * cell["diameter"]
    filled = np.flatnonzero((total[settled].mean(axis=0) > 0.5 * total[settled].mean(axis=0).max()) & (centres < top))
    bins = np.arange(filled[0], filled[-1] + 1)
    kinematic = times > (TRANSIENT if duration > 2 * TRANSIENT else SETTLE)
    with warnings.catch_warnings():  # bins above the layer are empty in every frame
        warnings.simplefilter("ignore", RuntimeWarning)
        u = np.nanmean(arrays["bin_velocity"][kinematic, :, 0], axis=0)
        stress = np.nanmean(arrays["bin_kinetic_stress"][kinematic], axis=0)
    solid = np.nanmean(arrays["bin_mass"][kinematic], axis=0) / (cell["areal_density"] * cell["length"] * np.diff(edges))
    profile = {
        "z_edges": edges[bins[0] : bins[-1] + 2],
        "K": stress[bins],
        "shear_rate": np.abs(np.gradient(u, centres))[bins],
        "solid_fraction": solid[bins],
    }
    phi = large[:, bins] / np.where(total[:, bins] > 0, total[:, bins], np.nan)
    # δ: the large grains' centroid less the bulk's, over the gap; the kinds' total areas from the settled frames
    area_small, area_large = float(np.median(small[settled].sum(axis=1))), float(np.median(large[settled].sum(axis=1)))
    z_small, z_large = arrays["centroids"][:, 0], arrays["centroids"][:, 1]
    z_all = (area_small * z_small + area_large * z_large) / (area_small + area_large)
    delta = (z_large - z_all) / gap
    # δ from the settled frames on: before, the loose start lattice stretches the heights ~3×
    delta_smooth = np.full(times.size, np.nan)
    delta_smooth[settled] = smoothed(times[settled], delta[settled], SMOOTH)
    window_edges = np.arange(0.0, duration + 1e-9, WINDOW)
    windows = []
    for lo, hi in zip(window_edges[:-1], window_edges[1:]):
        inside = (times > lo) & (times <= hi)
        windows.append({"from": float(lo), "to": float(hi), "phi": large[inside][:, bins].sum(axis=0) / total[inside][:, bins].sum(axis=0)})
    steady = times >= (1 - STEADY_FRACTION) * duration
    block = BLOCK if (STEADY_FRACTION * duration) / BLOCK >= 3 else 10.0
    rng = np.random.default_rng(19)
    draws = block_draws(times[steady], block, rng)
    steady_index = np.flatnonzero(steady)

    def steady_phi(index: np.ndarray) -> np.ndarray:
        return large[index][:, bins].sum(axis=0) / total[index][:, bins].sum(axis=0)

    delta_final = float(delta[steady].mean())
    delta_reps = np.array([delta[steady_index[d]].mean() for d in draws])
    centroid = z_large / gap
    half = half_time(times[settled], delta_smooth[settled], delta_final)
    half_reps = np.array([half_time(times[settled], delta_smooth[settled], value) for value in delta_reps])
    diffusivities = measured_tracers(arrays, cell, profile, kinematic)
    return {
        "duration": duration,
        "n_frames": int(times.size),
        "gap": gap,
        "top": top,
        "bins": bins,
        "profile": profile,
        "times": times,
        "delta": delta,
        "delta_smooth": delta_smooth,
        "phi": phi,
        "windows": windows,
        "steady_from": float((1 - STEADY_FRACTION) * duration),
        "block": block,
        "n_blocks": len(np.unique(np.floor((times[steady] - times[steady][0]) / block))),
        "steady_phi": steady_phi(steady_index),
        "steady_phi_replicates": np.array([steady_phi(steady_index[d]) for d in draws]),
        "delta_final": delta_final,
        "delta_final_interval": np.percentile(delta_reps, [2.5, 97.5]).tolist(),
        "delta_replicates": delta_reps,
        "centroid": float(centroid[steady].mean()),
        "centroid_replicates": np.array([centroid[steady_index[d]].mean() for d in draws]),
        "half_time": half,
        "half_time_replicates": half_reps,
        "area_fraction_large": area_large / (area_small + area_large),
        "initial_delta": float(delta_smooth[settled][0]),
        "psi6": float(np.mean(arrays["psi6"][settled])),
        "psi6_global": float(np.mean(arrays["psi6_global"][settled])),
        **diffusivities,
    }


def measured_tracers(arrays: dict[str, np.ndarray], cell: dict, profile: dict, frames: np.ndarray) -> dict:
    """Vertical D of the tracked small and large grains (m²/s), the τ each gives, and the one τ of the model (s)."""
    tracks = arrays["tracer_positions"][frames][:, :, 1]
    n_small = min(TRACERS, cell["n_small"])  # the order of ShearCell.tracer_ids: small ones first
    kinds = {"small": tracks[:, :n_small], "large": tracks[:, n_small:]}
    interval = float(np.median(np.diff(arrays["times"])))
    pressure = 0.5 * (profile["K"][:, 0] + profile["K"][:, 2])
    out = {}
    for name, heights in kinds.items():
        values = [measured_diffusivity(heights[:, k], interval, MSD_LAGS[COUETTE]) for k in range(heights.shape[1])]
        D = float(np.mean([v[0] for v in values]))
        visited = np.histogram(np.clip(heights.ravel(), profile["z_edges"][0], profile["z_edges"][-1]), profile["z_edges"])[0]
        sampled = float(np.sum(visited * pressure) / visited.sum())
        out[f"D_{name}"], out[f"tau_{name}"], out[f"msd_flatness_{name}"] = D, D / sampled, float(np.mean([v[1] for v in values]))
    out["tau"] = 0.5 * (out["tau_small"] + out["tau_large"])
    return out


def evolve(field: popbal.KinematicField, model: popbal.SegregationModel, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Snapshot times (s) and φ_l (times × bins) of the mixture released well mixed, over ``duration`` s (:data:`STAGES`)."""
    state: list[float] | np.ndarray = [0.5, 0.5]
    start, times, phis = 0.0, [0.0], [np.full(field.shape[1], 0.5)]
    for end, dt, every in STAGES:
        end = min(end, duration)
        if end <= start:
            continue
        n = max(int(round((end - start) / every)), 1) + 1
        run = popbal.evolve_mixture(
            field, [1.0, 2.0], state, end - start, dt=dt, model=model, n_snapshots=n, estimate_error=False, resolution="field"
        )
        times += list(start + run.times[1:])
        phis += list(run.snapshots[1:, 0, :, 1])
        state, start = run.snapshots[-1], end
    return np.array(times), np.array(phis)


def centroids(phi: np.ndarray, solid: np.ndarray, centres: np.ndarray, gap: float) -> tuple[np.ndarray, np.ndarray]:
    """δ = (z̄_large − z̄_all) / gap and z̄_large / gap of profiles φ_l (rows) on a column of solid fraction ``solid``."""
    weight = solid[None, :] * phi
    z_large = (weight * centres).sum(axis=1) / weight.sum(axis=1)
    z_all = float(np.sum(solid * centres) / solid.sum())
    return (z_large - z_all) / gap, z_large / gap


def l1(model: np.ndarray, dem: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """(1/H) ∫ |φ_model − φ_DEM| dz over the column, for each row of ``dem`` (and of ``model``, broadcast)."""
    return np.nansum(np.abs(model - dem) * widths, axis=-1) / widths.sum()


def solve(law: str, theta: tuple[float, ...], dem: dict, field: popbal.KinematicField, grain: float, lid: float) -> dict:
    """One law at coefficients ``theta``: its evolution, steady state and metrics against the DEM.

    Raises
    ------
    popbal.errors.ConvergenceError
        From the mixture solver, where a law's Péclet number is beyond it.
    """
    edges = dem["profile"]["z_edges"]
    widths, centres = np.diff(edges), 0.5 * (edges[1:] + edges[:-1])
    solid = np.clip(dem["profile"]["solid_fraction"], 1e-3, 1.0)
    model = None if law == "none" else law_model(law, theta, dem["tau"], grain, lid)
    if model is None:
        times = np.linspace(0.0, dem["duration"], int(dem["duration"]) + 2)
        history, steady = np.full((times.size, widths.size), 0.5), np.full(widths.size, 0.5)
    else:
        times, history = evolve(field, model, dem["duration"])
        steady = popbal.steady_mixture(field, [1.0, 2.0], [0.5, 0.5], model=model, estimate_error=False, resolution="field").phi[0, :, 1]
    delta, _ = centroids(history, solid, centres, dem["gap"])
    steady_delta, steady_centroid = (float(v[0]) for v in centroids(steady[None, :], solid, centres, dem["gap"]))
    windows = [history[(times > w["from"]) & (times <= w["to"])].mean(axis=0) for w in dem["windows"]]
    return {
        "theta": theta,
        "times": times,
        "history": history,
        "delta": delta,
        "steady": steady,
        "windows": windows,
        "half_time": half_time(times, delta, steady_delta) if model is not None else math.nan,
        "steady_delta": steady_delta,
        "steady_centroid": steady_centroid,
        "steady_l1": l1(steady, dem["steady_phi_replicates"], widths),
        "steady_l1_point": float(l1(steady, dem["steady_phi"], widths)),
        "transient_l1": float(np.mean([l1(m, w["phi"], widths) for m, w in zip(windows, dem["windows"])])),
    }


def predict(law: str, source: str, fit: dict | None, dem: dict, field: popbal.KinematicField, grain: float, lid: float) -> dict:
    """One law's predictions at each coefficient variant, with the metrics and their intervals.

    A variant the mixture solver cannot resolve is listed in ``unresolved``; the intervals are the hull
    over the resolved ones, and a law whose fitted point is unresolved gets NaN metrics. ``replicates``
    holds, per metric, the lower and upper hull ends of each of the :data:`REPLICATES` DEM replicates
    (``campaign_predict.hull_replicates``; the transient L1's are the coefficient hull in every
    replicate), from which the interval is drawn, so that seeds can be pooled replicate by replicate;
    NaN where the interval is.
    """
    results, unresolved = [], []
    for theta in coefficient_variants(fit) if fit else [()]:
        try:
            results.append(solve(law, theta, dem, field, grain, lid))
        except ConvergenceError as error:
            unresolved.append({"coefficients": list(theta), "message": str(error)})
            if not results:  # the fitted point itself: the law cannot be judged here
                break
    row = {
        "law": law,
        "fitted_on": source,
        "coefficients": [float(v) for v in fit["value"]] if fit else [],
        "coefficient_names": fit["names"] if fit else [],
        "unresolved": unresolved,
    }
    if not results:
        nan2 = [math.nan, math.nan]
        keys = ("steady_l1", "steady_centroid", "steady_centroid_miss", "steady_delta", "half_time", "half_time_miss", "transient_l1")
        return (
            row
            | dict.fromkeys(keys, math.nan)
            | {f"{k}_interval": nan2 for _, k in METRICS}
            | {"replicates": {k: unresolved_hull() for _, k in METRICS}, "_point": None}
        )
    point = results[0]
    centroid_miss = np.array([np.abs(r["steady_centroid"] - dem["centroid_replicates"]) for r in results])
    half_miss = np.array([r["half_time"] - dem["half_time_replicates"] for r in results])
    miss_point = abs(point["steady_centroid"] - dem["centroid"])
    half_point = point["half_time"] - dem["half_time"]
    finite = np.all(np.isfinite(half_miss)) and math.isfinite(half_point)
    l1_values = np.array([r["steady_l1"] for r in results])
    transient = [min(r["transient_l1"] for r in results), max(r["transient_l1"] for r in results)]
    return row | {
        "steady_l1": point["steady_l1_point"],
        "steady_l1_interval": hull_interval(l1_values, point["steady_l1_point"]),
        "steady_centroid": point["steady_centroid"],
        "steady_centroid_at_coefficient_ends": [r["steady_centroid"] for r in results[1:]],
        "steady_centroid_miss": miss_point,
        "steady_centroid_miss_interval": hull_interval(centroid_miss, miss_point),
        "steady_delta": point["steady_delta"],
        "half_time": point["half_time"],
        "half_time_at_coefficient_ends": [r["half_time"] for r in results[1:]],
        "half_time_miss": half_point,
        "half_time_miss_interval": hull_interval(half_miss, half_point) if finite else [math.nan, math.nan],
        "transient_l1": point["transient_l1"],
        "transient_l1_interval": transient,
        "replicates": {
            "steady_l1": hull_replicates(l1_values, point["steady_l1_point"]),
            "steady_centroid_miss": hull_replicates(centroid_miss, miss_point),
            "half_time_miss": hull_replicates(half_miss, half_point) if finite else unresolved_hull(),
            "transient_l1": [[transient[0]] * REPLICATES, [transient[1]] * REPLICATES],
        },
        "_point": point,
    }


def unresolved_hull() -> list[list[float]]:
    """The replicate hull of a metric without an interval: NaN at both ends of every replicate."""
    return [[math.nan] * REPLICATES, [math.nan] * REPLICATES]


def complete_segregation(dem: dict) -> dict:
    """The reference of complete segregation, large grains on top: its steady L1 [95 %] and z̄_large / gap.

    φ_l = 1 in the top bins holding the large grains' share of the column's solid area, 0 below, and
    the fraction that fills it in the bin between. The limit of a law whose drift outweighs D everywhere.
    """
    edges = dem["profile"]["z_edges"]
    widths, centres = np.diff(edges), 0.5 * (edges[1:] + edges[:-1])
    solid = np.clip(dem["profile"]["solid_fraction"], 1e-3, 1.0)
    volume = solid * widths
    from_top = np.cumsum(volume[::-1])[::-1]  # solid at and above each bin
    share = dem["area_fraction_large"] * volume.sum()
    phi = np.clip((share - (from_top - volume)) / volume, 0.0, 1.0)
    _, centroid = centroids(phi[None, :], solid, centres, dem["gap"])
    value = float(l1(phi, dem["steady_phi"], widths))
    return {
        "steady_l1": value,
        "steady_l1_interval": np.percentile(l1(phi, dem["steady_phi_replicates"], widths), [2.5, 97.5]).tolist(),
        "steady_centroid": float(centroid[0]),
        "phi_large": phi.tolist(),
    }


def records(rows: list[dict], run: str) -> list[dict]:
    """The predictions in the verdict's form ``{closure, fitted_on, predicted, metric, value, interval}``.

    Each also carries ``replicate_hull``: the lower and upper ends of the metric over the coefficient
    variants in each of the :data:`REPLICATES` DEM replicates (the row's ``replicates``), so that the
    verdict pools the seeds of this geometry as it does the intruder campaign's.
    """
    out = []
    for row in rows:
        for metric, key in METRICS:
            out.append(
                {
                    "closure": NONE if row["law"] == "none" else row["law"],
                    "fitted_on": None if row["law"] == "none" else row["fitted_on"],
                    "predicted": PREDICTED_NAME,
                    "in_sample": False,
                    "run": run,
                    "coefficients": row["coefficients"],
                    "metric": metric,
                    "value": row[key],
                    "interval": row[f"{key}_interval"],
                    "replicate_hull": [[round(v, 6) for v in end] for end in row["replicates"][key]],
                }
            )
    return out


def figure(path: Path, dem: dict, rows: list[dict]) -> None:
    """φ_l(z) measured against each law at a few windows and in the steady part, and δ(t) (PNG, written atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    edges = dem["profile"]["z_edges"]
    height = 0.5 * (edges[1:] + edges[:-1]) / dem["gap"]
    # the first window, and those holding t½ / 2, t½ and 3 t½ of the DEM (else 5, 15 and 60 s)
    marks = [0.5, 1.0, 3.0] if math.isfinite(dem["half_time"]) else []
    times = [m * dem["half_time"] for m in marks] or [5.0, 15.0, 60.0]
    picks = sorted({0, *(int(t // WINDOW) for t in times)} & set(range(len(dem["windows"]))))
    fig, axes = plt.subplots(1, len(picks) + 2, figsize=(2.8 * (len(picks) + 2), 4.2))
    rows = [row for row in rows if row["_point"] is not None]
    colours = plt.cm.tab20(np.linspace(0, 1, len(rows)))
    panels = [
        (dem["windows"][i]["phi"], lambda r, i=i: r["_point"]["windows"][i], f"{dem['windows'][i]['from']:g}–{dem['windows'][i]['to']:g} s")
        for i in picks
    ]
    panels.append(
        (
            dem["steady_phi"],
            lambda r: r["_point"]["steady"],
            f"steady ({dem['steady_from']:.0f}–{dem['duration']:.0f} s; model: steady state)",
        )
    )
    for ax, (measured_phi, model_phi, title) in zip(axes, panels):
        ax.plot(measured_phi, height, "ko", ms=3, label="DEM")
        for colour, row in zip(colours, rows):
            ax.plot(model_phi(row), height, color=colour, lw=1, label=f"{row['law']} ({row['fitted_on']})")
        ax.set_title(title, fontsize=8)
        ax.set_xlim(0, 1)
        ax.set_xlabel("φ_large")
    axes[0].set_ylabel("height / gap")
    ax = axes[-1]
    ax.plot(dem["times"], dem["delta_smooth"], "k", lw=1.5, label="DEM")
    for colour, row in zip(colours, rows):
        ax.plot(row["_point"]["times"], row["_point"]["delta"], color=colour, lw=1)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("δ = (z̄_large − z̄_all) / gap")
    ax.set_title("large grains' centroid", fontsize=8)
    axes[-2].legend(fontsize=5, loc="lower right")
    fig.tight_layout()
    temporary = path.with_suffix(".tmp.png")
    fig.savefig(temporary, dpi=120)
    plt.close(fig)
    temporary.replace(path)


def reading(dem: dict, rows: list[dict], partial: bool) -> list[str]:
    """What the numbers support and what they do not."""
    none = next(r for r in rows if r["law"] == "none")
    laws = [r for r in rows if r["law"] != "none" and r["_point"] is not None]
    unresolved = [r for r in rows if r["_point"] is None]
    better = [r for r in laws if r["steady_l1_interval"][1] < none["steady_l1_interval"][0]]
    best = min(laws, key=lambda r: r["steady_l1"])
    up = dem["delta_final_interval"][0] > 0
    lines = [
        f"**Reading.** The DEM mixture {'segregates, large grains up' if up else 'does not segregate detectably upwards'}: "
        f"δ∞ = {dem['delta_final']:+.3f} [{dem['delta_final_interval'][0]:+.3f}, {dem['delta_final_interval'][1]:+.3f}] of the gap "
        f"(from {dem['initial_delta']:+.3f} at {SETTLE:g} s), reached half-way at t½ = {dem['half_time']:.1f} s. "
        f"Best steady profile: {best['law']} fitted on the {best['fitted_on']} (L1 {best['steady_l1']:.3f} "
        f"[{best['steady_l1_interval'][0]:.3f}, {best['steady_l1_interval'][1]:.3f}], no segregation {none['steady_l1']:.3f}). "
        "Below no segregation's L1 beyond both intervals: "
        + (
            "; ".join(f"{r['law']} ({r['fitted_on']}, {r['steady_l1']:.3f}, t½ {r['half_time']:.1f} s)" for r in better)
            if better
            else "none"
        )
        + ".",
        *(
            [
                "",
                "Not resolved by popbal's mixture solver at the fitted coefficients (no prediction; "
                + "; ".join(f"{r['law']} ({r['fitted_on']}): {r['unresolved'][0]['message']}" for r in unresolved)
                + "). These laws' drift over this run's D gives a Péclet number at which the implicit steps and the "
                "steady Newton iteration fail on the 1-s̄ column (refined 4–16× they still fail in a trial on a synthetic "
                "run); their limit would be complete segregation, the reference row of the table.",
            ]
            if unresolved
            else []
        ),
        "",
        "**What this does not show.** One seed of one mixture (50:50, 1 : 2) in one geometry. The model runs on the "
        "run's time-mean kinematics, while the DEM's K, γ̇ and solid fraction change as the mixture segregates; the "
        "diffusivity is the tracked grains' measured one (one τ for both classes, "
        f"τ_small = {dem['tau_small'] * 1e3:.2f} ms, τ_large = {dem['tau_large'] * 1e3:.2f} ms), so a law's magnitude is "
        "judged with this run's D, not the fitting geometry's; the gravity laws' s̄ is the bed's harmonic mean (their "
        "rates scale as s̄ or s̄²). The rise time's interval covers only the uncertainty of the steady level, not the "
        "transient's own noise (one release).",
    ]
    if partial:
        lines += ["", f"**Partial run**: this reduction used {dem['duration']:.1f} s of flow (the run had not finished)."]
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="a mixture run under validation/dem/runs/campaign (e.g. e_seed1), or a run directory")
    parser.add_argument("--out", default=str(RESULTS), help="folder of the results (default validation/results)")
    parser.add_argument("--target", type=float, default=None, help="the run's planned duration, s (to flag a partial run)")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    directory = Path(args.run) if Path(args.run).is_dir() else RUNS / args.run
    name = directory.name
    arrays, state = gather(directory)
    cell = state["cell"]
    if "large_area_fraction" not in cell:
        raise SystemExit(f"{directory} is not a mixture run (its cell has no large_area_fraction); use campaign_reduce.py")
    dem = measured(arrays, cell)
    fits = json.loads(FITS.read_text(encoding="utf-8"))["fitted_coefficients"]
    field = column(dem["profile"], cell["length"], 0.0, dem["top"])
    lid = lid_pressure(dem["profile"], cell, field.mask[0])
    fractions = np.array([1 - cell["large_area_fraction"], cell["large_area_fraction"]])
    grain = cell["diameter"] / float(np.sum(fractions / np.array([1.0, cell["large_ratio"]])))  # harmonic mean
    rows, missing = [], []
    for law, source in (*LAWS, ("none", "-")):
        if law != "none" and source not in fits.get(law, {}):
            missing.append(f"{law} ({source})")
            continue
        fit = fits[law][source] if law != "none" else None
        if fit is not None and not all(math.isfinite(float(v)) for v in fit["value"]):
            continue
        solve_start = time.perf_counter()
        rows.append(predict(law, source, fit, dem, field, grain, lid))
        print(
            f"{law} ({source}): L1 {rows[-1]['steady_l1']:.3f}, t½ {rows[-1]['half_time']:.2f} s, {time.perf_counter() - solve_start:.0f} s",
            flush=True,
        )
    reference = complete_segregation(dem)
    out = Path(args.out)
    figure(out / f"dem_mixture_{name}.png", dem, rows)
    target = args.target if args.target is not None else state["time"]
    partial = dem["duration"] < target - 0.5
    elapsed = time.perf_counter() - start
    record = provenance(__file__)
    summary = {
        "run": name,
        "flow_time_used_s": dem["duration"],
        "n_frames": dem["n_frames"],
        "partial": partial,
        "gap_m": dem["gap"],
        "area_fraction_large": dem["area_fraction_large"],
        "psi6": dem["psi6"],
        "psi6_global": dem["psi6_global"],
        "diffusivity": {
            k: dem[k] for k in ("D_small", "D_large", "tau_small", "tau_large", "tau", "msd_flatness_small", "msd_flatness_large")
        },
        "grain_size_of_gravity_laws_m": grain,
        "lid_p_over_rho": lid,
        "measured": {
            "delta_final": dem["delta_final"],
            "delta_final_interval": dem["delta_final_interval"],
            "initial_delta": dem["initial_delta"],
            "half_time_s": dem["half_time"],
            "half_time_interval_s": np.nanpercentile(dem["half_time_replicates"], [2.5, 97.5]).tolist(),
            "steady_centroid": dem["centroid"],
            "steady_centroid_interval": np.percentile(dem["centroid_replicates"], [2.5, 97.5]).tolist(),
            "steady_from_s": dem["steady_from"],
            "block_s": dem["block"],
            "n_blocks": dem["n_blocks"],
            "z_edges_m": dem["profile"]["z_edges"].tolist(),
            "steady_phi_large": dem["steady_phi"].tolist(),
            "steady_phi_large_interval": np.percentile(dem["steady_phi_replicates"], [2.5, 97.5], axis=0).tolist(),
            "windows": [{"from": w["from"], "to": w["to"], "phi_large": w["phi"].tolist()} for w in dem["windows"]],
        },
        "predictions": [
            {k: v for k, v in row.items() if k not in ("_point", "replicates")}
            | {"steady_phi_large": row["_point"]["steady"].tolist() if row["_point"] else None}
            for row in rows
        ],
        "predictions_out_of_sample": records(rows, name),
        "laws_not_in_closure_fits": missing,
        "reference_complete_segregation": reference,
        "wall_time_s": elapsed,
        "provenance": record,
    }
    write_text_atomic(out / f"dem_mixture_{name}.json", json.dumps(summary, default=float) + "\n")
    measured_half = summary["measured"]["half_time_interval_s"]
    lines = [
        f"# Campaign run {name}: the bidisperse mixture's segregation out of sample",
        "",
        f"Written by `python validation/dem/campaign_mixture.py {name}` in {elapsed:.0f} s (method in its docstring), from "
        f"{dem['duration']:.1f} s of flow ({dem['n_frames']} frames){' — a partial run' if partial else ''}. Bulk: "
        f"{cell['n_small']} small (s̄ = {cell['diameter'] * 1e3:.1f} mm) and {cell['n_large']} large ({cell['large_ratio']:g} s̄) disks, "
        f"±{cell['polydispersity'] * 100:.0f} % each, large area fraction {dem['area_fraction_large']:.3f}; gap {dem['gap'] * 1e3:.1f} mm, "
        f"{dem['bins'].size} bins; ψ6 = {dem['psi6']:.2f} (global {dem['psi6_global']:.2f}). Coefficients from `closure_fits.json`, none fitted here.",
        "",
        "Measured (95 % intervals over resamples of "
        f"{dem['block']:g} s blocks of the steady part, {dem['steady_from']:.0f}–{dem['duration']:.0f} s, {dem['n_blocks']} blocks):",
        "",
        "| quantity | DEM |",
        "|---|---|",
        f"| δ∞ = (z̄_large − z̄_all) / gap, steady | {dem['delta_final']:+.3f} [{dem['delta_final_interval'][0]:+.3f}, {dem['delta_final_interval'][1]:+.3f}] |",
        f"| δ at {SETTLE:g} s (settled, well mixed) | {dem['initial_delta']:+.3f} |",
        f"| rise time t½ (δ reaches δ∞/2), s | {dem['half_time']:.2f} [{measured_half[0]:.2f}, {measured_half[1]:.2f}] |",
        f"| steady z̄_large / gap | {dem['centroid']:.3f} [{summary['measured']['steady_centroid_interval'][0]:.3f}, "
        f"{summary['measured']['steady_centroid_interval'][1]:.3f}] |",
        f"| D small, large (m²/s); τ small, large (ms) | {dem['D_small']:.3g}, {dem['D_large']:.3g}; {dem['tau_small'] * 1e3:.2f}, {dem['tau_large'] * 1e3:.2f} |",
        "",
        "| law | fitted on | coefficients | steady L1 [95 %] | steady z̄_large / gap | its miss [95 %] | t½ (s) | t½ miss (s) [95 %] | transient L1 [coefficient hull] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        coefficients = ", ".join(f"{n} = {v:.3g}" for n, v in zip(row["coefficient_names"], row["coefficients"])) or "–"
        if row["_point"] is None:
            lines.append(f"| {row['law']} | {row['fitted_on']} | {coefficients} | not resolved by the mixture solver | | | | | |")
            continue
        a, b, c, d = (
            row["steady_l1_interval"],
            row["steady_centroid_miss_interval"],
            row["half_time_miss_interval"],
            row["transient_l1_interval"],
        )
        lines.append(
            f"| {row['law']} | {row['fitted_on']} | {coefficients} | {row['steady_l1']:.3f} [{a[0]:.3f}, {a[1]:.3f}] | "
            f"{row['steady_centroid']:.3f} | {row['steady_centroid_miss']:.3f} [{b[0]:.3f}, {b[1]:.3f}] | {row['half_time']:.2f} | "
            f"{row['half_time_miss']:+.2f} [{c[0]:+.2f}, {c[1]:+.2f}] | {row['transient_l1']:.3f} [{d[0]:.3f}, {d[1]:.3f}] |"
        )
    a = reference["steady_l1_interval"]
    lines.append(
        f"| reference: complete segregation, large on top | – | – | {reference['steady_l1']:.3f} [{a[0]:.3f}, {a[1]:.3f}] | "
        f"{reference['steady_centroid']:.3f} | {abs(reference['steady_centroid'] - dem['centroid']):.3f} | | | |"
    )
    if missing:
        lines += ["", "Not in `closure_fits.json` (not predicted): " + ", ".join(missing) + "."]
    lines += ["", f"![φ_large measured and predicted](dem_mixture_{name}.png)", "", *reading(dem, rows, partial)]
    write_text_atomic(out / f"dem_mixture_{name}.md", with_provenance_line("\n".join(lines) + "\n", record))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
