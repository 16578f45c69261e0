"""The segregation velocity measured directly in the cell with the GT2-like belt, all sizes (issue 12, item 4).

    python validation/dem/run_cell.py gt2_s4.9  --belt gt2 --belt-friction 3 --belt-rolling-friction 4.56 --tilt 24.5 --intruders 4.9:3 --duration 150 --spin-up 20 --seed 24   # 1528 s wall
    python validation/dem/run_cell.py gt2_s4.9b --belt gt2 --belt-friction 3 --belt-rolling-friction 4.56 --tilt 24.5 --intruders 4.9:3 --duration 100 --spin-up 20 --seed 25   # 830 s wall
    python validation/dem/run_cell.py gt2_mixa  --belt gt2 --belt-friction 3 --belt-rolling-friction 4.56 --tilt 24.5 --intruders 1.6:3,2.1:3,3.4:3 --duration 150 --spin-up 20 --seed 31   # 2582 s wall (machine loaded by another session)
    python validation/dem/run_cell.py gt2_mixb  --belt gt2 --belt-friction 3 --belt-rolling-friction 4.56 --tilt 24.5 --intruders 1.6:3,2.1:3,3.4:3 --duration 150 --spin-up 20 --seed 32   # 2345 s wall
    python validation/dem/gt2_segregation.py        # 27–29 s (all sizes, the checks and the 4.9 comparison; 27.5 s on 15 Dec)

Reads the GT2 intruder runs: ``gt2_mixa`` and ``gt2_mixb`` (three intruders each of
s/s̄ = 1.6, 2.1 and 3.4 in one run; each intruder's size is in the run file's
``intruder_ratios``, and every size is selected from it on its own), and
``gt2_s4.9``, ``gt2_s4.9b`` (three 4.9 each). Writes
``validation/results/dem_gt2_segregation.{md,json}``.

**All sizes** (``SIZES``): each size's tracks on the GT2 field, which is the
merged ensemble of all four GT2 intruder runs (550 s of flow; every GT2 run
sampled the field with its intruders in it, and there is no intruder-free GT2
run of comparable length: ``gt2_tune3`` has 15 s). As a check each size is
also regressed on the field of its own two runs. Pooled: all sizes in one
regression (each with its own size factor, f and τ), the bootstrap resampling
each size's units apart, and per run the g-th run of every size together
(g = 0: ``gt2_mixa`` with ``gt2_s4.9``; g = 1: ``gt2_mixb`` with ``gt2_s4.9b``).

**The 4.9 comparison** (``CASES``, the results before the mixed runs, kept
reproducible: same fields, same bootstrap seeds): the 4.9 tracks on the field
of their own two runs (``gt2``), on the intruder-free 15 s field of
``gt2_tune3``, and the disk belt's 4.9 runs (``s4.9``, ``s4.9b``) on the disk
belt's intruder-free field run (``field``, as in ``segregation.py``) and on
the field of their own runs.

Method: that of ``validation/dem/segregation.py``, the library's segregation-velocity
study (:mod:`popbal.dem.velocity_study`, :mod:`popbal.fitting.velocity_fits`) with the
settings below — centred differences of the tracks at a lag of
0.1 s (0.02–0.2 s as a check) minus ū at the intruder's cell, block means on
3 × 3 cells (12 mm), û_obs = w − ū + D∇ln P with D = f τ p_k and τ from the
velocity autocorrelation, regression through the origin on each form (one
coefficient, sign free) on the interior blocks (and without the surface
layer), 95 % block bootstrap over 10 s stretches of the tracks, and the
coefficient of each run (seed) and of each intruder alone. Besides the
interior blocks and those below the surface layer, the fits are repeated on
the blocks where (∇·K)_z < 0 (K falls upward, so that 'up' and 'towards
higher K' disagree) and where it is > 0, and each kinetic-stress form is
fitted together with the shear-rate gravity form (two coefficients,
bootstrap intervals).
"""

from __future__ import annotations

import json
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from popbal.dem import StoredRun, load_run
from popbal.dem.intruders import meeting_fraction
from popbal.dem.run_tracks import sample_interval, size_tracks
from popbal.dem.segregation import FORMS
from popbal.dem.velocity_study import (
    SizePart,
    VelocitySetup,
    gradient_sign_masks,
    lag_samples,
    observe_blocks,
    run_setup,
    size_part,
    track_diffusivity,
)
from popbal.fitting.velocity_fits import FitsWithIntervals, fit_blocks, fits_with_intervals, pair_name
from popbal.io.atomic import write_text_atomic
from popbal.statistics import middle_profile

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # validation/: the shared provenance record
from provenance import provenance, with_provenance_line  # noqa: E402

HERE = Path(__file__).resolve().parent
RESULTS = HERE.parent / "results"
RUNS = HERE / "runs"
#: The GT2 intruder runs of each size (runs not (yet) stored are left out).
GT2_RUNS = {
    1.6: ("gt2_mixa", "gt2_mixb"),
    2.1: ("gt2_mixa", "gt2_mixb"),
    3.4: ("gt2_mixa", "gt2_mixb"),
    4.9: ("gt2_s4.9", "gt2_s4.9b"),
}
SIZES = tuple(GT2_RUNS)
#: The GT2 field: all four GT2 intruder runs merged.
GT2_FIELD = ("gt2_s4.9", "gt2_s4.9b", "gt2_mixa", "gt2_mixb")
#: The 4.9 comparison: name → (field runs, merged; intruder runs; size ratio).
RATIO = 4.9
CASES = {
    "gt2": (("gt2_s4.9", "gt2_s4.9b"), ("gt2_s4.9", "gt2_s4.9b"), RATIO),
    # check: the same tracks on the intruder-free 15 s field of the same cell (another seed)
    "gt2 on gt2_tune3 field": (("gt2_tune3",), ("gt2_s4.9", "gt2_s4.9b"), RATIO),
    "disks": (("field",), ("s4.9", "s4.9b"), RATIO),
    # check: the disk belt's tracks on the field of their own runs (the intruders in it), as for the GT2 case
    "disks on own field": (("s4.9", "s4.9b"), ("s4.9", "s4.9b"), RATIO),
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


def load_runs(names: tuple[str, ...]) -> list[StoredRun]:
    """The stored runs ``names``."""
    return [load_run(RUNS / f"{name}.npz") for name in names]


def field_setup(names: tuple[str, ...]) -> VelocitySetup:
    """The field of the merged runs ``names``, its closure drivers on cells, and the block masks of VARIANTS."""
    setup = run_setup(load_runs(names), block=BLOCK, surface_grains=SURFACE_GRAINS)
    setup.masks.update(gradient_sign_masks(setup))
    return setup


def near_contact_fraction(runs: list[tuple[np.ndarray, np.ndarray]], diameter: float) -> float | None:
    """Fraction of all frames in which two intruders of a run are within a bulk grain of touching (None: one intruder per run)."""
    frames = [(positions.shape[0], meeting_fraction(positions, ratios, diameter)) for positions, ratios in runs if positions.shape[1] > 1]
    total = sum(n for n, _ in frames)
    return sum(n * share for n, share in frames) / total if total else None


def fits_record(parts: list[SizePart], setup: VelocitySetup, rng: np.random.Generator, *, intervals: bool) -> dict[str, Any]:
    """The fits on every block mask (each form alone, the pairs of COMBINED, each form beside ∇ln P); with ``intervals``
    the block bootstrap, the fit of each run (the g-th of every part) and of each intruder (one part)."""
    result = {}
    for variant, mask in setup.masks.items():
        if intervals:
            found = fits_with_intervals(
                lambda weights: observe_blocks(parts, weights, setup),
                [part.sums.unit_group for part in parts],
                mask,
                rng,
                N_BOOT,
                pairs=COMBINED,
                track_of_unit=parts[0].track_of_unit if len(parts) == 1 else None,
            )
            result[variant] = _record(found.fits, found)
        else:
            result[variant] = _record(fit_blocks(observe_blocks(parts, [None] * len(parts), setup), mask, COMBINED), None)
    return result


def _record(fits: Any, found: FitsWithIntervals | None) -> dict[str, Any]:
    """The JSON record of one block selection's fits (and intervals)."""
    out: dict[str, Any] = {"mean_observed": fits.mean_observed.tolist(), "samples": fits.samples}
    for pair in COMBINED:
        both = fits.pairs[pair_name(pair)]
        out[pair_name(pair)] = {"coefficients": both.coefficients.tolist(), "r2": both.r2, "r2_uncentred": both.r2_uncentred}
    for name, fit in fits.forms.items():
        out[name] = {
            "coefficient": fit.coefficient,
            "r2": fit.r2,
            "r2_uncentred": fit.r2_uncentred,
            "n_blocks": fit.n_blocks,
            "mean_feature": fit.mean_feature.tolist(),
            "joint_coefficient": fit.joint_coefficient,
            "joint_minus_D": fit.joint_minus_D,
        }
    if found is None:
        return out
    for pair in COMBINED:
        out[pair_name(pair)]["intervals"] = found.pair_intervals(pair)
    out["mean_observed_interval"] = found.mean_observed_interval()
    for name in FORMS:
        out[name]["interval"] = found.interval(name)
        out[name]["bootstrap_positive"] = found.bootstrap_positive(name)
        out[name]["per_run"] = [item.forms[name].coefficient for item in found.per_run]
        out[name]["per_track"] = [item.forms[name].coefficient for item in found.per_track]
    for pair in COMBINED:
        out[pair_name(pair)]["per_run"] = [item.pairs[pair_name(pair)].coefficients.tolist() for item in found.per_run]
    return out


def analyse(
    setup: VelocitySetup, field_names: tuple[str, ...], run_names: tuple[str, ...], ratio: float, rng: np.random.Generator
) -> tuple[dict[str, Any], dict[int, SizePart]]:
    """The regression of the intruders of size ``ratio`` in the runs ``run_names`` on the field ``setup`` (of the runs
    ``field_names``), and its parts per lag (for pooling)."""
    runs = load_runs(run_names)
    tracks, interval = size_tracks(runs, ratio), sample_interval(runs)
    everyone = [(run.intruder_positions, run.intruder_ratios) for run in runs]
    # τ from the velocity autocorrelation of the lag-1 velocities minus their block mean
    samples1, values1 = lag_samples(setup, tracks, interval, 1, UNIT)
    diffusion = track_diffusivity(setup, samples1, values1, ratio, interval, VACF_FRAMES)
    sizes_in_runs = sorted({float(r) for _, ratios in everyone for r in ratios})
    entry: dict[str, Any] = {
        "size_ratio": ratio,
        "field_run": " + ".join(field_names),
        "runs": list(run_names),
        "intruders_per_run": [int(t.shape[1]) for t in tracks],
        "sizes_in_runs": sizes_in_runs,
        "intruder_seconds": float(sum(t.shape[0] * t.shape[1] for t in tracks) * interval),
        "velocity_correlation_time": diffusion.correlation_time.tolist(),
        "diffusivity": diffusion.diffusivity.tolist(),
        "path_mean_kinetic_pressure": diffusion.path_mean_kinetic_pressure,
        "tau": diffusion.tau,
        "centroid": np.nanmean(np.concatenate([t.reshape(-1, 2) for t in tracks]), axis=0).tolist(),
        "near_contact_fraction": near_contact_fraction([(t, np.full(t.shape[1], ratio)) for t in tracks], setup.diameter),
        "near_contact_fraction_any_size": near_contact_fraction(everyone, setup.diameter) if len(sizes_in_runs) > 1 else None,
        "lags": {},
    }
    parts = {}
    for lag in LAGS:
        samples, values = (samples1, values1) if lag == 1 else lag_samples(setup, tracks, interval, lag, UNIT)
        parts[lag] = size_part(setup, samples, values, ratio, diffusion.tau)
        entry["lags"][lag] = fits_record([parts[lag]], setup, rng, intervals=lag == MAIN_LAG)
    entry.update(field_summary(setup))
    return entry, parts


def field_summary(setup: VelocitySetup) -> dict[str, Any]:
    """Where K falls upward (block centres) and the field's checks and p_k profile."""
    x_edges, z_edges = setup.x_edges, setup.z_edges
    xc, zc = 0.5 * (x_edges[1:] + x_edges[:-1]), 0.5 * (z_edges[1:] + z_edges[:-1])
    where = np.nonzero(setup.masks["k_falls_upward"])
    middle = (xc[where[0]] > 0.2 * x_edges[-1]) & (xc[where[0]] < 0.8 * x_edges[-1])
    return {
        "k_falls_upward_blocks": {
            "n": int(where[0].size),
            "x": xc[where[0]].tolist(),
            "z": zc[where[1]].tolist(),
            "share_in_middle_60": float(np.mean(middle)) if where[0].size else 0.0,
        },
        "field": {
            "surface_tilt": setup.report.surface_tilt,
            "belt_slip": setup.report.belt_slip,
            "kinetic_pressure_profile": middle_profile(setup.field.grid, setup.field.kinetic_pressure).tolist(),
            "z": setup.field.grid.z.tolist(),
        },
    }


def stored(names: tuple[str, ...]) -> tuple[str, ...]:
    """The runs of ``names`` whose files exist."""
    return tuple(n for n in names if (RUNS / f"{n}.npz").is_file())


def analyse_sizes() -> dict[str, Any]:
    """Every GT2 size on the merged GT2 field (with intervals), pooled, and each size on the field of its own runs."""
    field_names = stored(GT2_FIELD)
    sizes = {ratio: stored(runs) for ratio, runs in GT2_RUNS.items()}
    sizes = {ratio: runs for ratio, runs in sizes.items() if runs}
    if not field_names or not sizes:
        return {}
    setup = field_setup(field_names)
    out: dict[str, Any] = {"field_runs": list(field_names), "sizes": {}, "own_field": {}}
    pooled_parts: dict[int, list[SizePart]] = {lag: [] for lag in LAGS}
    own_setups: dict[tuple[str, ...], VelocitySetup] = {}
    for ratio, runs in sizes.items():
        entry, parts = analyse(setup, field_names, runs, ratio, np.random.default_rng([BOOTSTRAP_SEED, 100, round(100 * ratio)]))
        out["sizes"][f"{ratio:g}"] = entry
        for lag, part in parts.items():
            pooled_parts[lag].append(part)
        if runs != field_names:
            if runs not in own_setups:
                own_setups[runs] = field_setup(runs)
            check, _ = analyse(own_setups[runs], runs, runs, ratio, np.random.default_rng([BOOTSTRAP_SEED, 200, round(100 * ratio)]))
            out["own_field"][f"{ratio:g}"] = check
    rng = np.random.default_rng([BOOTSTRAP_SEED, 100])
    out["pooled"] = {
        "runs_per_set": [[runs[g] for runs in sizes.values() if g < len(runs)] for g in range(max(len(r) for r in sizes.values()))],
        "lags": {lag: fits_record(parts, setup, rng, intervals=lag == MAIN_LAG) for lag, parts in pooled_parts.items()},
    }
    out.update(field_summary(setup))
    return out


def _interval(values: list[float]) -> str:
    return "[{:+.3g}, {:+.3g}]".format(*values)


def _values(values: list[float]) -> str:
    return ", ".join(f"{b:+.3g}" for b in values)


def sign_word(interval: list[float]) -> str:
    """'positive' / 'negative' if the 95 % interval excludes 0, else 'unresolved'."""
    low, high = interval
    return "positive" if low > 0 else "negative" if high < 0 else "unresolved (the interval contains 0)"


def lag_table(label: str, rows: list[tuple[str, dict[str, Any]]], interval: float) -> list[str]:
    """The lag check: β of each form on the interior blocks at each lag, a row per (name, entry) and form."""
    lines = [
        "",
        "### Lag check (interior blocks, β of each form at each lag)",
        "",
        f"| {label} | form | " + " | ".join(f"{lag * interval:.2f} s" for lag in LAGS) + " |",
        "|---|---|" + "---|" * len(LAGS),
    ]
    for name, entry in rows:
        for form in FORMS:
            lines.append(
                f"| {name} | {form} | " + " | ".join(f"{entry['lags'][lag]['interior'][form]['coefficient']:+.3g}" for lag in LAGS) + " |"
            )
    return lines


def sizes_markdown(gt2: dict[str, Any], interval: float) -> list[str]:
    """The tables of all GT2 sizes on the merged field, pooled, and the check on each size's own field."""
    lag = MAIN_LAG
    rows = list(gt2["sizes"].items()) + [("pooled", gt2["pooled"])]
    pair_ks, pair_dw = (" + ".join(pair) for pair in COMBINED)
    lines = [
        "",
        f"## All sizes on the GT2 field ({' + '.join(gt2['field_runs'])}, merged)",
        "",
        f"Field: surface tilt against the base {gt2['field']['surface_tilt']:+.1f}°, lowest row at "
        f"{gt2['field']['belt_slip']:.2f} of the belt speed. 'within a grain': frames in which two intruders of the "
        "size (of any size: all nine of a mixed run) are within a bulk grain of touching.",
        "",
        "| s/s̄ | runs | intruders per run | intruder-s | centroid x, z (mm) | within a grain (same size) | (any size) "
        "| τ_v x, z (s) | D_xx, D_zz (m²/s) | ⟨p_k⟩ path (m²/s²) | τ = D/(f ⟨p_k⟩) (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for size, entry in gt2["sizes"].items():
        d, tv = entry["diffusivity"], entry["velocity_correlation_time"]
        cx, cz = entry["centroid"]
        near, any_size = entry["near_contact_fraction"], entry["near_contact_fraction_any_size"]
        lines.append(
            f"| {size} | {', '.join(entry['runs'])} | {', '.join(map(str, entry['intruders_per_run']))} | {entry['intruder_seconds']:.0f} "
            f"| {cx * 1e3:.0f}, {cz * 1e3:.0f} | {'–' if near is None else format(near, '.1%')} "
            f"| {'–' if any_size is None else format(any_size, '.1%')} | {tv[0]:.3f}, {tv[1]:.3f} | {d[0]:.2e}, {d[1]:.2e} "
            f"| {entry['path_mean_kinetic_pressure']:.2e} | {entry['tau']:.3f} |"
        )
    lines += [
        "",
        f"### Each form alone, interior blocks, lag {lag * interval:.2f} s",
        "",
        "| s/s̄ | form | β | 95 % bootstrap | bootstrap share > 0 | per run | per intruder | 1/β (1/s) | R² centred | R² uncentred "
        "| β below the surface layer | blocks |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for size, entry in rows:
        fits = entry["lags"][lag]
        for name in FORMS:
            fit = fits["interior"][name]
            inverse = f"{1 / fit['coefficient']:+.3g}" if UNITS[name] == "s" else ""
            lines.append(
                f"| {size} | {name} | {fit['coefficient']:+.3g} {UNITS[name]} | {_interval(fit['interval'])} | {fit['bootstrap_positive']:.2f} "
                f"| {_values(fit['per_run'])} | {_values(fit['per_track'])} | {inverse} | {fit['r2']:.3f} | {fit['r2_uncentred']:.3f} "
                f"| {fits['no_surface'][name]['coefficient']:+.3g} | {fit['n_blocks']} |"
            )
    lines += [
        "",
        f"### Two forms together, interior blocks, lag {lag * interval:.2f} s (β [95 %], per run)",
        "",
        f"| s/s̄ | {pair_ks}: kinetic_stress | shear_gravity | R² centred (uncentred) | {pair_dw}: density_weighted | shear_gravity "
        "| R² centred (uncentred) |",
        "|---|---|---|---|---|---|---|",
    ]
    for size, entry in rows:
        fits = entry["lags"][lag]["interior"]
        cells = []
        for pair in (pair_ks, pair_dw):
            both = fits[pair]
            for k in range(2):
                cells.append(
                    f"{both['coefficients'][k]:+.3g} {_interval(both['intervals'][k])} ({_values([b[k] for b in both['per_run']])})"
                )
            cells.append(f"{both['r2']:.3f} ({both['r2_uncentred']:.3f})")
        lines.append(f"| {size} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"### Where K falls upward ((∇·K)_z < 0: 'up' and 'towards higher K' disagree), lag {lag * interval:.2f} s",
        "",
        "| s/s̄ | blocks | mean û_obs,z (mm/s) [95 %] | mean (1 − f)(∇·K)_z (m/s²) | kinetic_stress β [95 %] | shear_gravity β [95 %] "
        "| where K rises upward: kinetic_stress β [95 %] | shear_gravity β [95 %] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for size, entry in rows:
        down, up = entry["lags"][lag]["k_falls_upward"], entry["lags"][lag]["k_rises_upward"]
        lz, hz = down["mean_observed_interval"][1]
        lines.append(
            f"| {size} | {down['kinetic_stress']['n_blocks']} | {down['mean_observed'][1] * 1e3:+.1f} [{lz * 1e3:+.1f}, {hz * 1e3:+.1f}] "
            f"| {down['kinetic_stress']['mean_feature'][1]:+.4f} "
            f"| {down['kinetic_stress']['coefficient']:+.3g} {_interval(down['kinetic_stress']['interval'])} "
            f"| {down['shear_gravity']['coefficient']:+.3g} {_interval(down['shear_gravity']['interval'])} "
            f"| {up['kinetic_stress']['coefficient']:+.3g} {_interval(up['kinetic_stress']['interval'])} "
            f"| {up['shear_gravity']['coefficient']:+.3g} {_interval(up['shear_gravity']['interval'])} |"
        )
    blocks = gt2["k_falls_upward_blocks"]
    if blocks["n"]:
        lines += [
            "",
            f"The field has {blocks['n']} interior blocks where K falls upward, centres at z = {min(blocks['z']) * 1e3:.0f}–"
            f"{max(blocks['z']) * 1e3:.0f} mm (median {np.median(blocks['z']) * 1e3:.0f} mm), "
            f"{blocks['share_in_middle_60']:.0%} in the middle 60 % of the cell.",
        ]
    lines += [
        "",
        "Mean û_obs over the interior blocks (mm/s, x and z) [95 %]: "
        + "; ".join(
            "{}: ({:+.1f} [{:+.1f}, {:+.1f}], {:+.1f} [{:+.1f}, {:+.1f}])".format(
                size,
                e["lags"][lag]["interior"]["mean_observed"][0] * 1e3,
                *(np.array(e["lags"][lag]["interior"]["mean_observed_interval"][0]) * 1e3),
                e["lags"][lag]["interior"]["mean_observed"][1] * 1e3,
                *(np.array(e["lags"][lag]["interior"]["mean_observed_interval"][1]) * 1e3),
            )
            for size, e in rows
        )
        + ". Gravity points along (sin θ, −cos θ) = (+0.41, −0.91) at 24.5°.",
    ]
    lines += lag_table("s/s̄", rows, interval)
    if gt2["own_field"]:
        lines += [
            "",
            f"### Check: each size on the field of its own two runs (interior blocks, lag {lag * interval:.2f} s)",
            "",
            "| s/s̄ | field | τ (s) | kinetic_stress β [95 %] | R² | shear_gravity β [95 %] | R² | together: kinetic_stress | shear_gravity |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for size, entry in gt2["own_field"].items():
            fits = entry["lags"][lag]["interior"]
            ks, sg, both = fits["kinetic_stress"], fits["shear_gravity"], fits[pair_ks]
            lines.append(
                f"| {size} | {entry['field_run']} | {entry['tau']:.3f} | {ks['coefficient']:+.3g} {_interval(ks['interval'])} | {ks['r2']:.3f} "
                f"| {sg['coefficient']:+.3g} {_interval(sg['interval'])} | {sg['r2']:.3f} "
                f"| {both['coefficients'][0]:+.3g} {_interval(both['intervals'][0])} | {both['coefficients'][1]:+.3g} {_interval(both['intervals'][1])} |"
            )
        lines.append("")
        lines.append(
            "(4.9 on the field of its own runs is the case `gt2` of the 4.9 comparison below.)" if "4.9" not in gt2["own_field"] else ""
        )
    lines += sizes_findings(gt2)
    return lines


def sizes_findings(gt2: dict[str, Any]) -> list[str]:
    """The signs per size and pooled, and whether the kinetic-stress form holds, in sentences built from the numbers."""
    lag = MAIN_LAG
    pair = " + ".join(COMBINED[0])
    rows = list(gt2["sizes"].items()) + [("pooled", gt2["pooled"])]
    lines = ["", "### What the GT2 sizes show", ""]
    holds, beaten, negative, rise = [], [], [], []
    for size, entry in rows:
        fits = entry["lags"][lag]
        ks, sg, both = fits["interior"]["kinetic_stress"], fits["interior"]["shear_gravity"], fits["interior"][pair]
        down = fits["k_falls_upward"]
        runs_agree = sum(np.sign(b) == np.sign(ks["coefficient"]) for b in ks["per_run"])
        lines.append(
            f"- {size}: kinetic_stress alone {ks['coefficient']:+.3g} s {_interval(ks['interval'])} ({sign_word(ks['interval'])}; "
            f"the same sign in {runs_agree} of {len(ks['per_run'])} runs), c = 1/β = {1 / ks['coefficient']:.3g} 1/s, R² {ks['r2']:.3f} "
            f"(uncentred {ks['r2_uncentred']:.3f}); shear_gravity {sg['coefficient']:+.3g} {_interval(sg['interval'])}, R² {sg['r2']:.3f} "
            f"(uncentred {sg['r2_uncentred']:.3f}); together: kinetic_stress {both['coefficients'][0]:+.3g} {_interval(both['intervals'][0])} "
            f"({sign_word(both['intervals'][0])}), shear_gravity {both['coefficients'][1]:+.3g} {_interval(both['intervals'][1])}; "
            f"where K falls upward ({down['kinetic_stress']['n_blocks']} blocks) û_obs,z = {down['mean_observed'][1] * 1e3:+.1f} "
            f"[{down['mean_observed_interval'][1][0] * 1e3:+.1f}, {down['mean_observed_interval'][1][1] * 1e3:+.1f}] mm/s."
        )
        if ks["interval"][0] > 0 and all(b > 0 for b in ks["per_run"]):
            holds.append(size)
        if sg["r2"] > ks["r2"] and sg["r2_uncentred"] > ks["r2_uncentred"]:
            beaten.append(size)
        if both["intervals"][0][1] < 0:
            negative.append(size)
        if down["mean_observed_interval"][1][0] > 0:
            rise.append(size)
    names = [size for size, _ in rows]

    def which(chosen: list[str]) -> str:
        if chosen == names:
            return "every size and pooled"
        return ", ".join(chosen) if chosen else "no size"

    lines.append(
        f"- Summary: the kinetic-stress form alone is positive (large → higher K) in the 95 % interval and in every run for "
        f"{which(holds)}; the shear-rate gravity form has the higher R² (centred and uncentred) for {which(beaten)}; fitted "
        f"together, the kinetic-stress coefficient is negative (interval below 0) for {which(negative)}; where K falls upward "
        f"the intruders rise (interval above 0) for {which(rise)}."
    )
    return lines


def cases_markdown(record: dict[str, Any], interval: float) -> list[str]:
    """The 4.9 comparison (GT2 and disk belt, several fields), as before the mixed runs."""
    lines = [
        "",
        "## The 4.9 comparison: GT2 and disk belt on several fields",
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
            f"### Coefficients on the {title}, lag {MAIN_LAG * interval:.2f} s",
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
                    f"| {case} | {name} | {fit['coefficient']:+.3g} {UNITS[name]} | {_interval(fit['interval'])} | {fit['bootstrap_positive']:.2f} "
                    f"| {_values(fit['per_run'])} | {_values(fit['per_track'])} | {inverse} | "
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
                    f"{b:+.3g} {_interval(bounds)}"
                    for b, bounds in zip(fits[" + ".join(pair)]["coefficients"], fits[" + ".join(pair)]["intervals"])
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
        "Sample-weighted mean of each form (times its size factor) over the interior blocks, x and z: "
        + "; ".join(
            f"{case}: "
            + ", ".join(
                f"{name} ({e['lags'][MAIN_LAG]['interior'][name]['mean_feature'][0]:+.3g}, {e['lags'][MAIN_LAG]['interior'][name]['mean_feature'][1]:+.3g})"
                for name in FORMS
            )
            for case, e in record["cases"].items()
        )
        + " (m/s² for the kinetic-stress forms, m/s for the gravity ones).",
    ]
    lines += lag_table("case", list(record["cases"].items()), interval)
    lines += findings(record)
    return lines


def profile_markdown(record: dict[str, Any]) -> list[str]:
    """p_k(z) of every field used."""
    columns = {case: e["field"] for case, e in record["cases"].items()}
    if record.get("gt2"):
        columns = {"gt2, all four runs": record["gt2"]["field"], **columns}
    z = np.array(next(iter(columns.values()))["z"])
    lines = [
        "",
        "## p_k = tr K / 2 of each field (middle 60 % of the cell, 1e-3 m²/s²)",
        "",
        "| z (mm) | " + " | ".join(columns) + " |",
        "|---|" + "---|" * len(columns),
    ]
    for j in range(0, z.size, 2):
        cells = " | ".join(f"{field['kinetic_pressure_profile'][j] * 1e3:.2f}" for field in columns.values())
        lines.append(f"| {z[j] * 1e3:.0f} | {cells} |")
    return lines


def markdown(record: dict[str, Any]) -> str:
    interval = record["sample_interval"]
    lines = [
        "# The segregation velocity with the GT2-like belt: s/s̄ = " + ", ".join(record.get("gt2", {}).get("sizes", {})),
        "",
        f"Written by `{record['command']}` in {record['wall_time']:.0f} s. Method: the docstring of "
        "`validation/dem/gt2_segregation.py` (that of `validation/dem/segregation.py`, functions of "
        f"`popbal.dem.segregation`): blocks of {BLOCK * 4} mm, centred differences at lag {MAIN_LAG * interval:.2f} s, "
        f"95 % block bootstrap ({N_BOOT} resamples of {UNIT:.0f} s stretches of the tracks), the coefficient of each "
        "run (seed) and of each intruder alone. β > 0: large intruders go up the gradient of the form "
        "(for the kinetic-stress forms: towards higher K, β = +1/c); β < 0: towards lower K (β = −1/c).",
    ]
    if record.get("gt2"):
        lines += sizes_markdown(record["gt2"], interval)
    if record["cases"]:
        lines += cases_markdown(record, interval)
    lines += profile_markdown(record)
    lines.append("")
    return "\n".join(lines)


def findings(record: dict[str, Any]) -> list[str]:
    """The signs of the 4.9 comparison, in sentences built from the numbers."""
    lines = ["", "### Signs", ""]
    for case, entry in record["cases"].items():
        fits = entry["lags"][MAIN_LAG]["interior"]
        parts = []
        for name in FORMS:
            fit = fits[name]
            tracks, runs = fit["per_track"], fit["per_run"]
            agree = sum(np.sign(b) == np.sign(fit["coefficient"]) for b in tracks)
            agree_runs = sum(np.sign(b) == np.sign(fit["coefficient"]) for b in runs)
            parts.append(
                f"{name} {fit['coefficient']:+.3g} {_interval(fit['interval'])}, "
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
            f"- {case}, kinetic stress: alone β = {alone['coefficient']:+.3g} {_interval(alone['interval'])} "
            f"({sign_word(alone['interval'])}); fitted together with shear_gravity "
            f"β = {joint['coefficients'][0]:+.3g} {_interval(joint['intervals'][0])} "
            f"({sign_word(joint['intervals'][0])}), shear_gravity {joint['coefficients'][1]:+.3g} "
            f"{_interval(joint['intervals'][1])}; on the {down['kinetic_stress']['n_blocks']} "
            f"blocks where K falls upward (block centres at z = {min(entry['k_falls_upward_blocks']['z']) * 1e3:.0f}–"
            f"{max(entry['k_falls_upward_blocks']['z']) * 1e3:.0f} mm, median {np.median(entry['k_falls_upward_blocks']['z']) * 1e3:.0f} mm, "
            f"{entry['k_falls_upward_blocks']['share_in_middle_60']:.0%} in the middle 60 % of the cell; "
            f"(1 − f)(∇·K)_z = {down['kinetic_stress']['mean_feature'][1]:+.4f} m/s² on average where the intruders are) "
            f"the intruders move up at {down['mean_observed'][1] * 1e3:+.1f} [{lz * 1e3:+.1f}, {hz * 1e3:+.1f}] mm/s and "
            f"the kinetic-stress β alone is {down['kinetic_stress']['coefficient']:+.3g} "
            f"{_interval(down['kinetic_stress']['interval'])} "
            f"({sign_word(down['kinetic_stress']['interval'])}), shear_gravity {down['shear_gravity']['coefficient']:+.3g} "
            f"{_interval(down['shear_gravity']['interval'])}."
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
        lines.append(f"- Conclusion (4.9): {verdict}")
    return lines


def main() -> None:
    start = time.perf_counter()
    cases = {}
    for number, (case, (field_names, run_names, ratio)) in enumerate(CASES.items()):
        field_names, run_names = stored(field_names), stored(run_names)
        if not field_names or not run_names:
            print(f"skipping {case}: its run files are missing")
            continue
        rng = np.random.default_rng([BOOTSTRAP_SEED, number])
        cases[case], _ = analyse(field_setup(field_names), field_names, run_names, ratio, rng)
    gt2 = analyse_sizes()
    if not cases and not gt2:
        raise FileNotFoundError("no runs to analyse in validation/dem/runs/")
    first = next(iter(gt2["sizes"].values())) if gt2 else next(iter(cases.values()))
    record = {
        "command": " ".join(["python validation/dem/gt2_segregation.py", shlex.join(sys.argv[1:])]).strip(),
        "sizes": list(gt2.get("sizes", {})),
        "sample_interval": float(load_run(RUNS / f"{first['runs'][0]}.npz").provenance["sample_interval"]),
        "main_lag": MAIN_LAG,
        "gt2": gt2,
        "cases": cases,
    }
    record["wall_time"] = time.perf_counter() - start
    record["provenance"] = provenance(__file__)
    write_text_atomic(RESULTS / "dem_gt2_segregation.json", json.dumps(record, indent=2) + "\n")
    text = markdown(record)
    write_text_atomic(RESULTS / "dem_gt2_segregation.md", with_provenance_line(text, record["provenance"]))
    print(text)
    print(f"wrote {RESULTS / 'dem_gt2_segregation.md'} in {record['wall_time']:.0f} s")


if __name__ == "__main__":
    main()
