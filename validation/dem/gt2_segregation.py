"""The segregation velocity of s/s̄ = 4.9 intruders measured directly in the cell with the GT2-like belt (issue 12, item 4).

    python validation/dem/run_cell.py gt2_s4.9  --belt gt2 --belt-friction 3 --belt-rolling-friction 4.56 --tilt 24.5 --intruders 4.9:3 --duration 150 --spin-up 20 --seed 24   # 1528 s wall
    python validation/dem/run_cell.py gt2_s4.9b --belt gt2 --belt-friction 3 --belt-rolling-friction 4.56 --tilt 24.5 --intruders 4.9:3 --duration 100 --spin-up 20 --seed 25   # 830 s wall
    python validation/dem/gt2_segregation.py        # 10–20 s

Reads ``validation/dem/runs/gt2_s4.9.npz``: one run that sampled both the
kinematic field (with its three intruders in it) and the intruder tracks, and
for comparison the disk-belt cell's 4.9 runs (``s4.9``, ``s4.9b``) on the
disk-belt field run (``field``), analysed the same way. Writes
``validation/results/dem_gt2_segregation.{md,json}``.

Method: that of ``validation/dem/segregation.py`` with the functions of
:mod:`popbal.dem.segregation` — centred differences of the tracks at a lag of
0.1 s (0.02–0.2 s as a check) minus ū at the intruder's cell, block means on
3 × 3 cells (12 mm), û_obs = w − ū + D∇ln P with D = f τ p_k and τ from the
velocity autocorrelation, regression through the origin on each form (one
coefficient, sign free) on the interior blocks (and without the surface
layer), 95 % block bootstrap over 10 s stretches of the tracks, and the
coefficient of each run (seed) and of each intruder alone. The GT2 field is
that of its two intruder runs merged (the disk belt's intruder-free field
run is used for its case, as in ``segregation.py``); the GT2 tracks are also
regressed on the intruder-free 15 s field of ``gt2_tune3`` as a check, and
the disk belt's on its intruder runs' own fields. Besides the interior blocks
and those below the surface layer, the fits are repeated on the blocks where
(∇·K)_z < 0 (K falls upward, so that 'up' and 'towards higher K' disagree)
and where it is > 0, and each kinetic-stress form is fitted together with
the shear-rate gravity form (two coefficients, bootstrap intervals).
"""

from __future__ import annotations

import dataclasses
import json
import math
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from segregation import _plain, block_masks  # the same blocks and JSON conversion as the disk-belt analysis

from popbal.dem import load_run
from popbal.dem.field import dem_field, merged_ensemble
from popbal.dem.segregation import (
    FORMS,
    block_sums,
    cell_values,
    centred_velocities,
    closure_fields,
    coarse_edges,
    correlation_time,
    fit_through_origin,
    green_kubo_diffusivity,
    log_density_gradient,
    size_factor,
    unit_bootstrap,
    velocity_autocorrelation,
)
from popbal.io.atomic import write_text_atomic
from popbal.piv.reduction import bin_positions
from popbal.statistics import middle_profile

HERE = Path(__file__).resolve().parent
RESULTS = HERE.parent / "results"
RUNS = HERE / "runs"
RATIO = 4.9
#: The cases: name → (field runs, merged; intruder runs). Runs not (yet) stored are left out.
CASES = {
    "gt2": (("gt2_s4.9", "gt2_s4.9b"), ("gt2_s4.9", "gt2_s4.9b")),
    # check: the same tracks on the intruder-free 15 s field of the same cell (another seed)
    "gt2 on gt2_tune3 field": (("gt2_tune3",), ("gt2_s4.9", "gt2_s4.9b")),
    "disks": (("field",), ("s4.9", "s4.9b")),
    # check: the disk belt's tracks on the field of their own runs (the intruders in it), as for the GT2 case
    "disks on own field": (("s4.9", "s4.9b"), ("s4.9", "s4.9b")),
}
BLOCK = 3
LAGS = (1, 2, 5, 10)
MAIN_LAG = 5
VACF_FRAMES = 50
UNIT = 10.0
N_BOOT = 200
SURFACE_GRAINS = 2.0
BOOTSTRAP_SEED = 49
#: Pairs of forms fitted together (a kinetic-stress form and the shear-rate gravity form).
COMBINED = (("kinetic_stress", "shear_gravity"), ("density_weighted", "shear_gravity"))
VARIANTS = {
    "interior": "interior blocks",
    "no_surface": f"interior blocks below the surface layer ({SURFACE_GRAINS:g} grains)",
    "k_falls_upward": "interior blocks where (∇·K)_z < 0 (K falls upward: 'up' and 'towards higher K' disagree)",
    "k_rises_upward": "interior blocks where (∇·K)_z > 0",
}
UNITS = {"kinetic_stress": "s", "density_weighted": "s", "shear_gravity": "–", "pressure_gravity": "–"}


def observed(sums: Any, weights: np.ndarray | None, x_edges: np.ndarray, z_edges: np.ndarray, f: float, tau: float) -> dict[str, np.ndarray]:
    """Block count, w − ū, ∇ln P, û_obs = w − ū + f τ p_k ∇ln P and the forms (times their size factor)."""
    count, mean = sums.means(weights)
    grad = log_density_gradient(count.reshape(sums.shape), x_edges, z_edges).reshape(-1, 2)
    return {
        "count": count,
        "plain": mean[:, 0:2],
        "gradient": grad,
        "target": mean[:, 0:2] + (f * tau * mean[:, 2])[:, None] * grad,
        "features": mean[:, 3:],
    }


def bootstrap_statistic(fits: dict[str, Any]) -> list[float]:
    """What the bootstrap resamples: each form's β, the pairs' two β, the mean û_obs."""
    return (
        [fits[name]["coefficient"] for name in FORMS]
        + [b for pair in COMBINED for b in fits[" + ".join(pair)]["coefficients"]]
        + list(fits["mean_observed"])
    )


def fit_forms(sums: Any, weights: np.ndarray | None, mask: np.ndarray, x_edges: np.ndarray, z_edges: np.ndarray, f: float, tau: float) -> dict[str, Any]:
    """Each form alone on û_obs, and jointly with ∇ln P on w − ū (D free)."""
    blocks = observed(sums, weights, x_edges, z_edges, f, tau)
    w = np.where(mask.ravel(), blocks["count"], 0.0)
    good = (w > 0) & np.all(np.isfinite(blocks["target"]), axis=1)
    out: dict[str, Any] = {
        "mean_observed": np.average(blocks["target"][good], axis=0, weights=w[good]).tolist(),
        "samples": float(w[good].sum()),
    }
    for pair in COMBINED:
        both = fit_through_origin(blocks["target"], [blocks["features"][:, 2 * FORMS.index(n) : 2 * FORMS.index(n) + 2] for n in pair], w)
        out[" + ".join(pair)] = {"coefficients": both.coefficients.tolist(), "r2": both.r2, "r2_uncentred": both.r2_uncentred}
    for k, name in enumerate(FORMS):
        feature = blocks["features"][:, 2 * k : 2 * k + 2]
        fit = fit_through_origin(blocks["target"], [feature], w)
        joint = fit_through_origin(blocks["plain"], [feature, blocks["gradient"]], w)
        out[name] = {
            "coefficient": float(fit.coefficients[0]),
            "r2": fit.r2,
            "r2_uncentred": fit.r2_uncentred,
            "n_blocks": fit.n_blocks,
            "mean_feature": np.average(feature[good], axis=0, weights=w[good]).tolist(),
            "joint_coefficient": float(joint.coefficients[0]),
            "joint_minus_D": float(joint.coefficients[1]),
        }
    return out


def merged_run(names: tuple[str, ...]) -> Any:
    """The stored run of ``names[0]`` with the ensembles of all the runs merged (first halves together, second halves together)."""
    runs = [load_run(RUNS / f"{name}.npz") for name in names]
    if len(runs) == 1:
        return runs[0]
    halves = tuple(merged_ensemble(tuple(run.halves[k] for run in runs)) for k in range(2))
    return dataclasses.replace(runs[0], halves=halves, times=np.concatenate([run.times for run in runs]))


def analyse(field_names: tuple[str, ...], run_names: tuple[str, ...], rng: np.random.Generator) -> dict[str, Any]:
    """The regression of one case (field runs, intruder runs of size RATIO)."""
    field_run = merged_run(field_names)
    field, report = dem_field(field_run)
    cell = field_run.provenance["cell"]
    diameter = float(cell["diameter"])
    tilt = math.radians(cell["tilt"])
    gravity = (math.sin(tilt), -math.cos(tilt))
    grid = field.grid
    closures = closure_fields(field, report.packing_fraction, gravity, diameter)
    ux, uz = field.cell_velocity
    arrays = np.concatenate([np.stack([ux, uz, field.kinetic_pressure])] + [closures[name] for name in FORMS])
    x_edges, z_edges = coarse_edges(grid.x_edges, BLOCK), coarse_edges(grid.z_edges, BLOCK)
    masks = block_masks(field, report, x_edges, z_edges, diameter)
    # where (∇·K)_z, averaged over the block's bed cells, points down (K falls upward) or up
    nbx, nbz = x_edges.size - 1, z_edges.size - 1
    driver = np.where(grid.mask, closures["kinetic_stress"][1], 0.0)[: nbx * BLOCK, : nbz * BLOCK]
    cells = grid.mask[: nbx * BLOCK, : nbz * BLOCK].reshape(nbx, BLOCK, nbz, BLOCK).sum(axis=(1, 3))
    block_z = driver.reshape(nbx, BLOCK, nbz, BLOCK).sum(axis=(1, 3)) / np.maximum(cells, 1)
    masks["k_falls_upward"] = masks["interior"] & (block_z < 0)
    masks["k_rises_upward"] = masks["interior"] & (block_z > 0)
    tracks, interval = [], None
    for name in run_names:
        run = load_run(RUNS / f"{name}.npz")
        tracks.append(run.intruder_positions[:, np.isclose(run.intruder_ratios, RATIO)])
        interval = float(run.provenance["sample_interval"])
    f = 1.0 / RATIO
    # τ from the velocity autocorrelation of the lag-1 velocities minus their block mean
    samples1 = centred_velocities(tracks, interval, 1, UNIT)
    values1 = cell_values(grid, arrays, samples1.position)
    _, w1 = block_sums(samples1, samples1.velocity, x_edges, z_edges).means()
    block = bin_positions(samples1.position[:, 0], samples1.position[:, 1], x_edges, z_edges)
    fluct = samples1.velocity - np.where(block[:, None] >= 0, w1[np.maximum(block, 0)], np.nan)
    vacf = velocity_autocorrelation(samples1.per_track(fluct), VACF_FRAMES)
    diffusivity = green_kubo_diffusivity(vacf, interval)
    path_pk = float(np.nanmean(values1[:, 2]))
    tau = float(diffusivity.mean()) / (f * path_pk)
    entry: dict[str, Any] = {
        "field_run": " + ".join(field_names),
        "runs": list(run_names),
        "intruder_seconds": float(sum(t.shape[0] * t.shape[1] for t in tracks) * interval),
        "velocity_correlation_time": correlation_time(vacf, interval).tolist(),
        "diffusivity": diffusivity.tolist(),
        "path_mean_kinetic_pressure": path_pk,
        "tau": tau,
        "centroid": np.nanmean(np.concatenate([t.reshape(-1, 2) for t in tracks]), axis=0).tolist(),
        "near_contact_fraction": near_contact_fraction(tracks, RATIO * diameter + diameter),
        "lags": {},
    }
    for lag in LAGS:
        samples = samples1 if lag == 1 else centred_velocities(tracks, interval, lag, UNIT)
        values = values1 if lag == 1 else cell_values(grid, arrays, samples.position)
        columns = [samples.velocity - values[:, 0:2], values[:, 2:3]]
        columns += [size_factor(name, RATIO) * values[:, 3 + 2 * k : 5 + 2 * k] for k, name in enumerate(FORMS)]
        sums = block_sums(samples, np.hstack(columns), x_edges, z_edges)
        result = {}
        for variant, mask in masks.items():
            fits = fit_forms(sums, None, mask, x_edges, z_edges, f, tau)
            if lag == MAIN_LAG:
                draws = unit_bootstrap(
                    [sums.counts.shape[0]],
                    lambda weights: bootstrap_statistic(fit_forms(sums, weights[0], mask, x_edges, z_edges, f, tau)),
                    N_BOOT,
                    rng,
                )
                for k, pair in enumerate(COMBINED):
                    columns_ = draws[:, len(FORMS) + 2 * k : len(FORMS) + 2 * k + 2]
                    fits[" + ".join(pair)]["intervals"] = np.percentile(columns_, [2.5, 97.5], axis=0).T.tolist()
                observed_draws = draws[:, len(FORMS) + 2 * len(COMBINED) :]
                fits["mean_observed_interval"] = np.percentile(observed_draws, [2.5, 97.5], axis=0).T.tolist()
                # each intruder (GT2: three in one run) or each run (disks: one intruder each) alone
                track_of_unit = np.zeros(samples.n_units, int)
                track_of_unit[samples.unit] = samples.track
                for k, name in enumerate(FORMS):
                    fits[name]["per_run"] = [
                        fit_forms(sums, (sums.unit_group == g).astype(float), mask, x_edges, z_edges, f, tau)[name]["coefficient"]
                        for g in np.unique(sums.unit_group)
                    ]
                    fits[name]["interval"] = np.percentile(draws[:, k], [2.5, 97.5]).tolist()
                    fits[name]["bootstrap_positive"] = float(np.mean(draws[:, k] > 0))
                    fits[name]["per_track"] = [
                        fit_forms(sums, (track_of_unit == t).astype(float), mask, x_edges, z_edges, f, tau)[name]["coefficient"]
                        for t in np.unique(track_of_unit)
                    ]
            result[variant] = fits
        entry["lags"][lag] = result
    xc, zc = 0.5 * (x_edges[1:] + x_edges[:-1]), 0.5 * (z_edges[1:] + z_edges[:-1])
    where = np.nonzero(masks["k_falls_upward"])
    entry["k_falls_upward_blocks"] = {
        "n": int(where[0].size),
        "x": xc[where[0]].tolist(),
        "z": zc[where[1]].tolist(),
        "share_in_middle_60": float(np.mean((xc[where[0]] > 0.2 * x_edges[-1]) & (xc[where[0]] < 0.8 * x_edges[-1]))) if where[0].size else 0.0,
    }
    entry["field"] = {
        "surface_tilt": report.surface_tilt,
        "belt_slip": report.belt_slip,
        "kinetic_pressure_profile": middle_profile(field.grid, field.kinetic_pressure).tolist(),
        "z": grid.z.tolist(),
    }
    return entry


def near_contact_fraction(tracks: list[np.ndarray], distance: float) -> float | None:
    """Fraction of the frames in which two intruders of a run are closer than ``distance`` (None: one intruder per run)."""
    hits, frames = 0, 0
    for positions in tracks:
        n = positions.shape[1]
        if n < 2:
            continue
        gaps = [np.hypot(*(positions[:, i] - positions[:, j]).T) for i in range(n) for j in range(i + 1, n)]
        hits += int(np.sum(np.min(gaps, axis=0) < distance))
        frames += positions.shape[0]
    return hits / frames if frames else None


def markdown(record: dict[str, Any]) -> str:
    interval = record["sample_interval"]
    lines = [
        "# The segregation velocity of s/s̄ = 4.9 intruders with the GT2-like belt",
        "",
        f"Written by `{record['command']}` in {record['wall_time']:.0f} s. Method: the docstring of "
        "`validation/dem/gt2_segregation.py` (that of `validation/dem/segregation.py`, functions of "
        f"`popbal.dem.segregation`): blocks of {BLOCK * 4} mm, centred differences at lag {MAIN_LAG * interval:.2f} s, "
        f"95 % block bootstrap ({N_BOOT} resamples of {UNIT:.0f} s stretches of the tracks), the coefficient of each "
        "run (seed) and of each intruder alone. β > 0: large intruders go up the gradient of the form "
        "(for the kinetic-stress forms: towards higher K, β = +1/c); β < 0: towards lower K (β = −1/c).",
        "",
        "| case | field run | intruder runs | intruder-s | surface tilt (°) | belt slip | centroid x, z (mm) | frames with intruders within a grain | D_xx, D_zz (m²/s) | τ = D/(f ⟨p_k⟩) (s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for case, entry in record["cases"].items():
        d = entry["diffusivity"]
        cx, cz = entry["centroid"]
        lines.append(
            f"| {case} | {entry['field_run']} | {', '.join(entry['runs'])} | {entry['intruder_seconds']:.0f} | "
            f"{entry['field']['surface_tilt']:+.1f} | {entry['field']['belt_slip']:.2f} | {cx * 1e3:.0f}, {cz * 1e3:.0f} | "
            f"{'–' if entry['near_contact_fraction'] is None else format(entry['near_contact_fraction'], '.1%')} | "
            f"{d[0]:.2e}, {d[1]:.2e} | {entry['tau']:.3f} |"
        )
    for variant, title in VARIANTS.items():
        lines += [
            "",
            f"## Coefficients on the {title}, lag {MAIN_LAG * interval:.2f} s",
            "",
            "| case | form | β | 95 % bootstrap | bootstrap share > 0 | per run | per intruder | 1/β (1/s) | R² centred | R² uncentred | β with D free | −D fitted (m²/s) | blocks |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for case, entry in record["cases"].items():
            fits = entry["lags"][MAIN_LAG][variant]
            for name in FORMS:
                fit = fits[name]
                inverse = f"{1 / fit['coefficient']:+.3g}" if UNITS[name] == "s" else ""
                lines.append(
                    f"| {case} | {name} | {fit['coefficient']:+.3g} {UNITS[name]} | "
                    "[{:+.3g}, {:+.3g}]".format(*fit["interval"])
                    + f" | {fit['bootstrap_positive']:.2f} | {', '.join(f'{b:+.3g}' for b in fit['per_run'])} | "
                    f"{', '.join(f'{b:+.3g}' for b in fit['per_track'])} | {inverse} | "
                    f"{fit['r2']:.3f} | {fit['r2_uncentred']:.3f} | {fit['joint_coefficient']:+.3g} | {fit['joint_minus_D']:+.2e} | {fit['n_blocks']} |"
                )
        lines.append("")
        for case, entry in record["cases"].items():
            fits = entry["lags"][MAIN_LAG][variant]
            (lx, hx), (lz, hz) = fits["mean_observed_interval"]
            mx, mz = fits["mean_observed"]
            pairs = "; ".join(
                f"{' + '.join(pair)}: β = "
                + ", ".join(
                    f"{b:+.3g} [{lo:+.3g}, {hi:+.3g}]"
                    for b, (lo, hi) in zip(fits[" + ".join(pair)]["coefficients"], fits[" + ".join(pair)]["intervals"])
                )
                + f", R² {fits[' + '.join(pair)]['r2']:.3f} (uncentred {fits[' + '.join(pair)]['r2_uncentred']:.3f})"
                for pair in COMBINED
            )
            kx, kz = fits["kinetic_stress"]["mean_feature"]
            lines.append(
                f"- {case}: {fits['samples']:.0f} samples; mean û_obs = ({mx * 1e3:+.1f} [{lx * 1e3:+.1f}, {hx * 1e3:+.1f}], "
                f"{mz * 1e3:+.1f} [{lz * 1e3:+.1f}, {hz * 1e3:+.1f}]) mm/s, mean (1 − f)∇·K = ({kx:+.4f}, {kz:+.4f}) m/s²; "
                f"two forms together: {pairs}."
            )
    lines += [
        "",
        "Sample-weighted mean of û_obs over the interior blocks (mm/s, x and z): "
        + "; ".join(
            f"{case}: ({e['lags'][MAIN_LAG]['interior']['mean_observed'][0] * 1e3:+.1f}, {e['lags'][MAIN_LAG]['interior']['mean_observed'][1] * 1e3:+.1f})"
            for case, e in record["cases"].items()
        )
        + ".",
        "",
        "Sample-weighted mean of each form (times its size factor) over the same blocks, x and z: "
        + "; ".join(
            f"{case}: " + ", ".join(
                f"{name} ({e['lags'][MAIN_LAG]['interior'][name]['mean_feature'][0]:+.3g}, {e['lags'][MAIN_LAG]['interior'][name]['mean_feature'][1]:+.3g})"
                for name in FORMS
            )
            for case, e in record["cases"].items()
        )
        + " (m/s² for the kinetic-stress forms, m/s for the gravity ones).",
        "",
        "## Lag check (interior blocks, β of each form at each lag)",
        "",
        "| case | form | " + " | ".join(f"{lag * interval:.2f} s" for lag in LAGS) + " |",
        "|---|---|" + "---|" * len(LAGS),
    ]
    for case, entry in record["cases"].items():
        for name in FORMS:
            lines.append(
                f"| {case} | {name} | " + " | ".join(f"{entry['lags'][lag]['interior'][name]['coefficient']:+.3g}" for lag in LAGS) + " |"
            )
    lines += findings(record)
    z = np.array(record["cases"][next(iter(record["cases"]))]["field"]["z"])
    lines += [
        "",
        "## p_k = tr K / 2 of each case's field (middle 60 % of the cell, 1e-3 m²/s²)",
        "",
        "| z (mm) | " + " | ".join(record["cases"]) + " |",
        "|---|" + "---|" * len(record["cases"]),
    ]
    for j in range(0, z.size, 2):
        cells = " | ".join(f"{e['field']['kinetic_pressure_profile'][j] * 1e3:.2f}" for e in record["cases"].values())
        lines.append(f"| {z[j] * 1e3:.0f} | {cells} |")
    lines.append("")
    return "\n".join(lines)


def sign_word(interval: list[float]) -> str:
    """'positive' / 'negative' if the 95 % interval excludes 0, else 'unresolved'."""
    low, high = interval
    return "positive" if low > 0 else "negative" if high < 0 else "unresolved (the interval contains 0)"


def findings(record: dict[str, Any]) -> list[str]:
    """The signs, in sentences built from the numbers."""
    lines = ["", "## Signs", ""]
    for case, entry in record["cases"].items():
        fits = entry["lags"][MAIN_LAG]["interior"]
        parts = []
        for name in FORMS:
            fit = fits[name]
            tracks, runs = fit["per_track"], fit["per_run"]
            agree = sum(np.sign(b) == np.sign(fit["coefficient"]) for b in tracks)
            agree_runs = sum(np.sign(b) == np.sign(fit["coefficient"]) for b in runs)
            parts.append(
                f"{name} {fit['coefficient']:+.3g} [{fit['interval'][0]:+.3g}, {fit['interval'][1]:+.3g}], "
                f"{sign_word(fit['interval'])}, the same sign in {agree_runs} of {len(runs)} runs and "
                f"{agree} of {len(tracks)} intruders alone"
            )
        lines.append(f"- {case}: " + "; ".join(parts) + ".")
    pair = " + ".join(COMBINED[0])
    for case, entry in record["cases"].items():
        fits = entry["lags"][MAIN_LAG]
        alone = fits["interior"]["kinetic_stress"]
        joint = fits["interior"][pair]
        down = fits["k_falls_upward"]
        (lz, hz) = down["mean_observed_interval"][1]
        lines.append(
            f"- {case}, kinetic stress: alone β = {alone['coefficient']:+.3g} [{alone['interval'][0]:+.3g}, "
            f"{alone['interval'][1]:+.3g}] ({sign_word(alone['interval'])}); fitted together with shear_gravity "
            f"β = {joint['coefficients'][0]:+.3g} [{joint['intervals'][0][0]:+.3g}, {joint['intervals'][0][1]:+.3g}] "
            f"({sign_word(joint['intervals'][0])}), shear_gravity {joint['coefficients'][1]:+.3g} "
            f"[{joint['intervals'][1][0]:+.3g}, {joint['intervals'][1][1]:+.3g}]; on the {down['kinetic_stress']['n_blocks']} "
            f"blocks where K falls upward (block centres at z = {min(entry['k_falls_upward_blocks']['z']) * 1e3:.0f}–"
            f"{max(entry['k_falls_upward_blocks']['z']) * 1e3:.0f} mm, median {np.median(entry['k_falls_upward_blocks']['z']) * 1e3:.0f} mm, "
            f"{entry['k_falls_upward_blocks']['share_in_middle_60']:.0%} in the middle 60 % of the cell; "
            f"(1 − f)(∇·K)_z = {down['kinetic_stress']['mean_feature'][1]:+.4f} m/s² on average where the intruders are) "
            f"the intruders move up at {down['mean_observed'][1] * 1e3:+.1f} [{lz * 1e3:+.1f}, {hz * 1e3:+.1f}] mm/s and "
            f"the kinetic-stress β alone is {down['kinetic_stress']['coefficient']:+.3g} "
            f"[{down['kinetic_stress']['interval'][0]:+.3g}, {down['kinetic_stress']['interval'][1]:+.3g}] "
            f"({sign_word(down['kinetic_stress']['interval'])}), shear_gravity {down['shear_gravity']['coefficient']:+.3g} "
            f"[{down['shear_gravity']['interval'][0]:+.3g}, {down['shear_gravity']['interval'][1]:+.3g}]."
        )
    def confounded(case: str) -> bool:
        """Kinetic stress alone positive, beside the gravity form negative, and a rise where K falls upward."""
        fits = record["cases"][case]["lags"][MAIN_LAG]
        alone = fits["interior"]["kinetic_stress"]["interval"]
        joint = fits["interior"][pair]["intervals"][0]
        rise = fits["k_falls_upward"]["mean_observed_interval"][1]
        return alone[0] > 0 and joint[1] < 0 and rise[0] > 0

    if "gt2" in record["cases"]:
        alone = record["cases"]["gt2"]["lags"][MAIN_LAG]["interior"]["kinetic_stress"]["interval"]
        if confounded("gt2"):
            also = ", as with the disk belt," if "disks" in record["cases"] and confounded("disks") else ""
            verdict = (
                f"With the GT2 belt{also} the kinetic-stress form alone has the positive sign "
                "(large → higher K), but only because K and 'up' point the same way over most of the visited "
                "blocks: where K falls upward the intruders still rise, and fitted beside the gravity form the "
                "kinetic-stress coefficient is negative. The drift is 'up, against gravity, with the shear rate', "
                "not 'towards higher K'."
            )
        elif alone[0] > 0:
            verdict = "With the GT2 belt the kinetic-stress form alone has the positive sign (large → higher K)."
        elif alone[1] < 0:
            verdict = "With the GT2 belt the kinetic-stress form alone has the negative sign (large → lower K)."
        else:
            verdict = "The GT2 runs do not resolve the sign of the kinetic-stress form."
        lines.append(f"- Conclusion: {verdict}")
    return lines


def main() -> None:
    start = time.perf_counter()
    cases = {}
    for number, (case, (field_names, run_names)) in enumerate(CASES.items()):
        field_names, run_names = (tuple(n for n in names if (RUNS / f"{n}.npz").is_file()) for names in (field_names, run_names))
        if not field_names or not run_names:
            print(f"skipping {case}: its run files are missing")
            continue
        cases[case] = analyse(field_names, run_names, np.random.default_rng([BOOTSTRAP_SEED, number]))
    if not cases:
        raise FileNotFoundError("no runs to analyse in validation/dem/runs/")
    first = next(iter(cases.values()))
    record = {
        "command": " ".join(["python validation/dem/gt2_segregation.py", shlex.join(sys.argv[1:])]).strip(),
        "size_ratio": RATIO,
        "sample_interval": float(load_run(RUNS / f"{first['runs'][0]}.npz").provenance["sample_interval"]),
        "cases": cases,
    }
    record["wall_time"] = time.perf_counter() - start
    write_text_atomic(RESULTS / "dem_gt2_segregation.json", json.dumps(_plain(record), indent=2) + "\n")
    text = markdown(record)
    write_text_atomic(RESULTS / "dem_gt2_segregation.md", text)
    print(text)
    print(f"wrote {RESULTS / 'dem_gt2_segregation.md'} in {record['wall_time']:.0f} s")


if __name__ == "__main__":
    main()
