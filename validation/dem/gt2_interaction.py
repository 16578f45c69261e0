"""Do the GT2 intruders interact? The fits of gt2_segregation.py without the close encounters (issue 12).

    python validation/dem/gt2_interaction.py     # after gt2_segregation.py; 51–54 s (50.7 s wall alone on 15 Dec, 54 s beside another job)

Reads the GT2 intruder runs (``gt2_mixa``, ``gt2_mixb``: three intruders each of
s/s̄ = 1.6, 2.1 and 3.4 in one run; ``gt2_s4.9``, ``gt2_s4.9b``: three 4.9) and
``validation/results/dem_gt2_segregation.json`` (τ of each size and the
all-samples fits, as a check). Writes ``validation/results/dem_gt2_interaction.{md,json}``.

**Distance.** For every intruder and frame, the surface gap to the nearest other
intruder of the same run, in bulk grain diameters d = 6.6 mm:
``(|x_a − x_b| − (s_a + s_b) d / 2) / d`` (s: diameter over d; the measure of
``popbal.dem.intruders.meeting_fraction``, 'within a grain of touching' = gap < 1).
A velocity sample at frame t is a centred difference over t − L … t + L (L = 0.1 s);
it is kept if the gap stays above the threshold over that whole window.

**Fits.** Those of ``gt2_segregation.py`` (:mod:`popbal.dem.velocity_study` and
:mod:`popbal.fitting.velocity_fits`, with its settings), on the GT2 field (all four
runs merged), interior blocks, lag 0.1 s, each size at its measured τ, the
200-resample block bootstrap of 10 s stretches with the same seeds: each form
alone and kinetic stress beside shear_gravity, on all samples (reproducing
dem_gt2_segregation.json to the last digit) and on the kept samples only. The
kept samples give the block means and weights; ∇ln P in û_obs is that of all the
samples (P is the intruders' density; the JSON also has the fit with P of the kept
samples). The change from all samples has its own 95 % interval: both fits on the
same bootstrap resamples, percentiles of the difference.

**Neighbours.** For the 1.6 and 2.1 intruders of the mixed runs: which size the
nearest other intruder has, and how often a 3.4 is within 1 and 2 grains, in the
same run and, as the baseline of intruders that only share the flow (no
interaction), against the intruders of the other mixed run at the same frame index
(the same 8 other slots, the same sizes).
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from gt2_segregation import (  # the GT2 study's runs and settings
    BLOCK,
    BOOTSTRAP_SEED,
    COMBINED,
    GT2_FIELD,
    GT2_RUNS,
    MAIN_LAG,
    N_BOOT,
    RESULTS,
    RUNS,
    SURFACE_GRAINS,
    UNIT,
    stored,
)

from popbal.dem import load_run
from popbal.dem.run_tracks import sample_interval, size_tracks
from popbal.dem.segregation import FORMS, unit_bootstrap
from popbal.dem.velocity_study import SizePart, VelocitySetup, lag_samples, observe_blocks, run_setup, size_part
from popbal.fitting.velocity_fits import FitsWithIntervals, fit_blocks, fits_with_intervals, pair_name

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # validation/: the shared provenance record
from provenance import provenance, with_provenance_line  # noqa: E402

#: Kept: samples whose nearest other intruder stays farther than this (surface gap, bulk diameters) over the velocity window.
THRESHOLDS = (1.0, 2.0, 3.0)
PAIR = pair_name(COMBINED[0])
#: The statistics of BlockFits.statistic reported here: index in its list and label.
REPORTED = {
    "kinetic_stress": FORMS.index("kinetic_stress"),
    "shear_gravity": FORMS.index("shear_gravity"),
    "pair_kinetic_stress": len(FORMS),
    "pair_shear_gravity": len(FORMS) + 1,
}
MIXED = ("gt2_mixa", "gt2_mixb")
SMALL = (1.6, 2.1)
PARTNER = 3.4
#: Shells of surface gap (bulk diameters) counted around the small intruders; the first starts below 0 because the
#: soft contacts of the DEM overlap by up to 0.1 d (the smallest same-run gap is −0.097), so that in the other-run
#: baseline only the positions a touching intruder could take count, not overlaps that exclusion forbids.
SHELLS = ((-0.1, 1.0), (1.0, 2.0))


def gaps(a: np.ndarray, ratios_a: np.ndarray, b: np.ndarray, ratios_b: np.ndarray, diameter: float) -> np.ndarray:
    """Surface gaps (frames, n_a, n_b) between the intruders at ``a`` (frames, n_a, 2) and at ``b``, in bulk diameters."""
    centre = np.linalg.norm(a[:, :, None, :] - b[:, None, :, :], axis=-1)
    return (centre - 0.5 * (ratios_a[:, None] + ratios_b[None, :]) * diameter) / diameter


def nearest(a: np.ndarray, ratios: np.ndarray, b: np.ndarray, diameter: float) -> np.ndarray:
    """Each intruder's gap (frames, n) to the nearest intruder at ``b`` in another slot (``b`` = ``a``: the nearest other one)."""
    gap = gaps(a, ratios, b, ratios, diameter)
    n = ratios.size
    gap[:, np.arange(n), np.arange(n)] = np.inf
    return gap.min(axis=-1)


def window_minimum(gap: np.ndarray, lag: int) -> np.ndarray:
    """The smallest gap over frames t − lag … t + lag, for the centre frames t = lag … n − lag − 1 (as centred_velocities)."""
    return np.lib.stride_tricks.sliding_window_view(gap, 2 * lag + 1, axis=0).min(axis=-1)


def sample_gaps(run_names: tuple[str, ...], ratio: float, diameter: float, lag: int, *, other_run: bool = False) -> np.ndarray:
    """The window-minimum nearest gap of every velocity sample of the size ``ratio``, in the order of centred_velocities.

    With ``other_run`` the gap is to the intruders of the other run of the two (the same
    other slots, at the same frame index, wrapped round where that run is shorter): a
    filter that removes samples where intruders tend to be, without any interaction.
    """
    runs = [load_run(RUNS / f"{name}.npz") for name in run_names]
    if other_run and len(runs) != 2:
        raise ValueError(f"the other-run filter needs two runs, got {run_names}")
    out = []
    for g, run in enumerate(runs):
        others = run.intruder_positions
        if other_run:
            partner = runs[1 - g]
            if not np.array_equal(run.intruder_ratios, partner.intruder_ratios):
                raise ValueError(f"{run_names} hold their sizes in different slots")
            others = partner.intruder_positions[np.arange(others.shape[0]) % partner.intruder_positions.shape[0]]
        low = window_minimum(nearest(run.intruder_positions, run.intruder_ratios, others, diameter), lag)
        out += [low[:, k] for k in np.flatnonzero(np.isclose(run.intruder_ratios, ratio))]
    return np.concatenate(out)


def interior_fits(parts: list[SizePart], setup: VelocitySetup, rng: np.random.Generator) -> FitsWithIntervals:
    """The fits of gt2_segregation.py on the interior blocks, with the block bootstrap, per run and (one part) per intruder."""
    return fits_with_intervals(
        lambda weights: observe_blocks(parts, weights, setup),
        [part.sums.unit_group for part in parts],
        setup.masks["interior"],
        rng,
        N_BOOT,
        pairs=COMBINED,
        track_of_unit=parts[0].track_of_unit if len(parts) == 1 else None,
    )


def summary(found: FitsWithIntervals) -> dict[str, Any]:
    """β and 95 % of kinetic_stress and shear_gravity alone and of the pair, with the per-run values."""
    record: dict[str, Any] = {"samples": found.fits.samples}
    for name in ("kinetic_stress", "shear_gravity"):
        fit = found.fits.forms[name]
        record[name] = {
            "coefficient": fit.coefficient,
            "interval": found.interval(name),
            "per_run": [item.forms[name].coefficient for item in found.per_run],
            "per_track": [item.forms[name].coefficient for item in found.per_track],
            "r2": fit.r2,
            "n_blocks": fit.n_blocks,
        }
    pair = found.fits.pairs[PAIR]
    record["pair"] = {
        "coefficients": pair.coefficients.tolist(),
        "intervals": found.pair_intervals(COMBINED[0]),
        "per_run": [item.pairs[PAIR].coefficients.tolist() for item in found.per_run],
        "r2": pair.r2,
    }
    return record


def statistic(parts: list[SizePart], weights: list[np.ndarray | None], setup: VelocitySetup) -> np.ndarray:
    """The reported coefficients of BlockFits.statistic for one set of parts."""
    values = fit_blocks(observe_blocks(parts, weights, setup), setup.masks["interior"], COMBINED).statistic()
    return np.array([values[k] for k in REPORTED.values()])


def compare(all_parts: list[SizePart], kept_parts: list[SizePart], setup: VelocitySetup, rng: np.random.Generator) -> dict[str, Any]:
    """The change kept − all of the reported coefficients, and its 95 % interval (both on the same resamples)."""
    point = statistic(kept_parts, [None] * len(kept_parts), setup) - statistic(all_parts, [None] * len(all_parts), setup)
    draws = unit_bootstrap(
        [part.sums.counts.shape[0] for part in all_parts],
        lambda w: statistic(kept_parts, w, setup) - statistic(all_parts, w, setup),
        N_BOOT,
        rng,
    )
    low, high = np.percentile(draws, [2.5, 97.5], axis=0)
    return {name: {"change": float(point[k]), "interval": [float(low[k]), float(high[k])]} for k, name in enumerate(REPORTED)}


def kept_coefficients(parts: list[SizePart], setup: VelocitySetup) -> dict[str, float]:
    """kinetic_stress and shear_gravity alone on the parts (all their units)."""
    fits = fit_blocks(observe_blocks(parts, [None] * len(parts), setup), setup.masks["interior"], COMBINED)
    return {name: fits.forms[name].coefficient for name in ("kinetic_stress", "shear_gravity")}


def neighbours(diameter: float) -> dict[str, Any]:
    """For the small intruders of the mixed runs: the nearest other intruder's size, and how often a 3.4 is close, same run vs the other run."""
    runs = {name: load_run(RUNS / f"{name}.npz") for name in stored(MIXED)}
    if len(runs) < 2:
        return {}
    (a, ra), (b, rb) = ((run.intruder_positions, run.intruder_ratios) for run in runs.values())
    if not np.array_equal(ra, rb):
        raise ValueError("the mixed runs hold their sizes in different slots")
    frames = min(a.shape[0], b.shape[0])
    pairings = {
        "same run": [gaps(p, ra, p, ra, diameter) for p in (a, b)],
        "other run (no interaction)": [gaps(a[:frames], ra, b[:frames], rb, diameter), gaps(b[:frames], rb, a[:frames], ra, diameter)],
    }
    n = ra.size
    out: dict[str, Any] = {}
    for size in SMALL:
        rows = {}
        for pairing, matrices in pairings.items():
            gap = np.concatenate([g[:, np.isclose(ra, size)] for g in matrices])  # (frames, small, n)
            gap[:, np.arange(gap.shape[1]), np.flatnonzero(np.isclose(ra, size))] = np.inf  # not its own slot
            closest = gap.argmin(axis=-1)
            to_partners = gap[:, :, np.isclose(ra, PARTNER)]
            partner = to_partners.min(axis=-1)
            rows[pairing] = {
                "nearest_is": {f"{s:g}": float(np.mean(np.isclose(ra[closest], s))) for s in sorted(set(ra.tolist()))},
                "partner_within_1": float(np.mean(partner < 1)),
                "partner_within_2": float(np.mean(partner < 2)),
                "partner_in_shell": {
                    f"{low:g}..{high:g}": float(np.mean(np.any((to_partners >= low) & (to_partners < high), axis=-1)))
                    for low, high in SHELLS
                },
                "any_within_1": float(np.mean(gap.min(axis=-1) < 1)),
                "nearest_within_1_is_partner": float(np.mean(np.isclose(ra[closest], PARTNER)[gap.min(axis=-1) < 1])),
                "median_gap_to_partner": float(np.median(partner)),
            }
        out[f"{size:g}"] = rows
    out["shells"] = [f"{low:g}..{high:g}" for low, high in SHELLS]
    out["slots"] = f"{n} intruders per run: " + ", ".join(f"{np.isclose(ra, s).sum()} × {s:g}" for s in sorted(set(ra.tolist())))
    return out


def main() -> None:
    start = time.perf_counter()
    segregation = json.loads((RESULTS / "dem_gt2_segregation.json").read_text(encoding="utf-8"))["gt2"]
    field_names = stored(GT2_FIELD)
    if segregation["field_runs"] != list(field_names):
        raise ValueError(f"dem_gt2_segregation.json used the field {segregation['field_runs']}, the run files are {field_names}")
    setup = run_setup([load_run(RUNS / f"{name}.npz") for name in field_names], block=BLOCK, surface_grains=SURFACE_GRAINS)
    lag = MAIN_LAG
    sizes: dict[str, Any] = {}
    parts: dict[str, list[SizePart]] = {"all": []} | {f"{t:g}": [] for t in THRESHOLDS}
    local_parts: dict[str, list[SizePart]] = {f"{t:g}": [] for t in THRESHOLDS}
    placebo_parts: dict[str, list[SizePart]] = {f"{t:g}": [] for t in THRESHOLDS}
    for ratio, runs in GT2_RUNS.items():
        runs = stored(runs)
        if not runs:
            continue
        label = f"{ratio:g}"
        stored_entry = segregation["sizes"][label]
        tau = float(stored_entry["tau"])
        loaded = [load_run(RUNS / f"{name}.npz") for name in runs]
        interval = sample_interval(loaded)
        samples, values = lag_samples(setup, size_tracks(loaded, ratio), interval, lag, UNIT)
        gap = sample_gaps(runs, ratio, setup.diameter, lag)
        placebo_gap = sample_gaps(runs, ratio, setup.diameter, lag, other_run=True)
        if gap.size != samples.position.shape[0]:
            raise RuntimeError("the gaps and the velocity samples are out of step")
        seed = [BOOTSTRAP_SEED, 100, round(100 * ratio)]
        whole = size_part(setup, samples, values, ratio, tau)
        all_fits = interior_fits([whole], setup, np.random.default_rng(seed))
        reference = stored_entry["lags"][str(lag)]["interior"]
        for name in ("kinetic_stress", "shear_gravity"):
            coefficient, interval_ = all_fits.fits.forms[name].coefficient, all_fits.interval(name)
            if coefficient != reference[name]["coefficient"] or interval_ != reference[name]["interval"]:
                raise RuntimeError(f"{label}: the all-samples {name} fit differs from dem_gt2_segregation.json; rerun gt2_segregation.py")
        parts["all"].append(whole)
        entry: dict[str, Any] = {
            "runs": list(runs),
            "tau": tau,
            "velocity_samples": int(gap.size),
            "gap_quantiles": dict(zip(("10", "25", "50"), np.percentile(gap, [10, 25, 50]).tolist())),
            "all": summary(all_fits),
            "kept": {},
        }
        for threshold in THRESHOLDS:
            keep = gap > threshold
            kept = size_part(setup, samples, values, ratio, tau, keep)
            local = dataclasses.replace(kept, density=None)
            fits = interior_fits([kept], setup, np.random.default_rng(seed))
            entry["kept"][f"{threshold:g}"] = {
                "share_of_samples": float(keep.mean()),
                "share_of_block_weight": fits.fits.samples / all_fits.fits.samples,
                **summary(fits),
                "change": compare([whole], [kept], setup, np.random.default_rng([*seed, 7])),
                "density_of_kept": kept_coefficients([local], setup),
            }
            placebo_keep = placebo_gap > threshold
            placebo = size_part(setup, samples, values, ratio, tau, placebo_keep)
            entry["kept"][f"{threshold:g}"]["other_run_filter"] = {
                "share_of_samples": float(placebo_keep.mean()),
                "change": compare([whole], [placebo], setup, np.random.default_rng([*seed, 7])),
            }
            parts[f"{threshold:g}"].append(kept)
            local_parts[f"{threshold:g}"].append(local)
            placebo_parts[f"{threshold:g}"].append(placebo)
        sizes[label] = entry
        print(f"s/s̄ = {label}: {time.perf_counter() - start:.0f} s", flush=True)

    rng_seed = [BOOTSTRAP_SEED, 100]
    pooled_all = interior_fits(parts["all"], setup, np.random.default_rng(rng_seed))
    reference = segregation["pooled"]["lags"][str(lag)]["interior"]
    if pooled_all.fits.forms["kinetic_stress"].coefficient != reference["kinetic_stress"]["coefficient"]:
        raise RuntimeError("the pooled all-samples fit differs from dem_gt2_segregation.json; rerun gt2_segregation.py")
    pooled: dict[str, Any] = {"all": summary(pooled_all), "kept": {}}
    total = sum(part.sums.counts.sum() for part in parts["all"])
    for threshold in THRESHOLDS:
        key = f"{threshold:g}"
        fits = interior_fits(parts[key], setup, np.random.default_rng(rng_seed))
        pooled["kept"][key] = {
            "share_of_samples": float(sum(part.sums.counts.sum() for part in parts[key]) / total),
            "share_of_block_weight": fits.fits.samples / pooled_all.fits.samples,
            **summary(fits),
            "change": compare(parts["all"], parts[key], setup, np.random.default_rng([*rng_seed, 7])),
            "other_run_filter": {
                "share_of_samples": float(sum(part.sums.counts.sum() for part in placebo_parts[key]) / total),
                "change": compare(parts["all"], placebo_parts[key], setup, np.random.default_rng([*rng_seed, 7])),
            },
            "density_of_kept": kept_coefficients(local_parts[key], setup),
        }
    record = {
        "command": "python validation/dem/gt2_interaction.py",
        "field_runs": list(field_names),
        "lag_seconds": lag * interval,
        "distance": "surface gap to the nearest other intruder of the run over the bulk diameter d, smallest over the velocity window",
        "diameter": setup.diameter,
        "thresholds": list(THRESHOLDS),
        "sizes": sizes,
        "pooled": pooled,
        "neighbours": neighbours(setup.diameter),
    }
    record["wall_time"] = time.perf_counter() - start
    record["provenance"] = provenance(__file__)
    (RESULTS / "dem_gt2_interaction.json").write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    text = markdown(record)
    (RESULTS / "dem_gt2_interaction.md").write_text(with_provenance_line(text, record["provenance"]), encoding="utf-8")
    print(text)
    print(f"wall time {record['wall_time']:.0f} s")


def _interval(values: list[float]) -> str:
    return "[{:+.3g}, {:+.3g}]".format(*values)


def _beta(value: float, interval: list[float]) -> str:
    return f"{value:+.3g} {_interval(interval)}"


def markdown(record: dict[str, Any]) -> str:
    rows = list(record["sizes"].items()) + [("pooled", record["pooled"])]
    lines = [
        "# Do the GT2 intruders interact? The segregation fits without close encounters",
        "",
        f"Written by `{record['command']}` in {record['wall_time']:.0f} s. Method: the docstring of "
        "`validation/dem/gt2_interaction.py` (the fits of `gt2_segregation.py`: GT2 field, interior blocks, lag "
        f"{record['lag_seconds']:.2f} s, each size at its τ, 95 % block bootstrap of 10 s stretches). Distance: the surface "
        f"gap to the nearest other intruder of the same run over the bulk diameter ({record['diameter'] * 1e3:.1f} mm), the "
        "smallest over the velocity sample's window; 'gap > 1' keeps the samples with no other intruder within a grain of "
        "touching over the window. β > 0: up the gradient of the form. Δ: kept − all, 95 % on the same resamples.",
        "",
        "| s/s̄ | samples | kept | kinetic_stress alone β [95 %] | Δ [95 %] | shear_gravity alone β [95 %] | Δ [95 %] "
        "| beside shear_gravity: kinetic_stress β [95 %] | Δ [95 %] | shear_gravity β [95 %] "
        "| other-run filter: kept | Δ kinetic_stress alone [95 %] | Δ beside shear_gravity [95 %] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for size, entry in rows:
        a = entry["all"]
        lines.append(
            f"| {size} | all | 100 % | {_beta(a['kinetic_stress']['coefficient'], a['kinetic_stress']['interval'])} | "
            f"| {_beta(a['shear_gravity']['coefficient'], a['shear_gravity']['interval'])} | "
            f"| {_beta(a['pair']['coefficients'][0], a['pair']['intervals'][0])} | "
            f"| {_beta(a['pair']['coefficients'][1], a['pair']['intervals'][1])} | | | |"
        )
        for threshold, kept in entry["kept"].items():
            change, placebo = kept["change"], kept["other_run_filter"]
            lines.append(
                f"| {size} | gap > {threshold} | {kept['share_of_samples']:.0%} "
                f"| {_beta(kept['kinetic_stress']['coefficient'], kept['kinetic_stress']['interval'])} "
                f"| {_beta(change['kinetic_stress']['change'], change['kinetic_stress']['interval'])} "
                f"| {_beta(kept['shear_gravity']['coefficient'], kept['shear_gravity']['interval'])} "
                f"| {_beta(change['shear_gravity']['change'], change['shear_gravity']['interval'])} "
                f"| {_beta(kept['pair']['coefficients'][0], kept['pair']['intervals'][0])} "
                f"| {_beta(change['pair_kinetic_stress']['change'], change['pair_kinetic_stress']['interval'])} "
                f"| {_beta(kept['pair']['coefficients'][1], kept['pair']['intervals'][1])} "
                f"| {placebo['share_of_samples']:.0%} "
                f"| {_beta(placebo['change']['kinetic_stress']['change'], placebo['change']['kinetic_stress']['interval'])} "
                f"| {_beta(placebo['change']['pair_kinetic_stress']['change'], placebo['change']['pair_kinetic_stress']['interval'])} |"
            )
    lines += [
        "",
        "kinetic_stress in s, shear_gravity dimensionless. 'kept': share of the size's velocity samples. Other-run filter: "
        "the same threshold on the gap to the intruders of the other run (same frame index), which removes samples where "
        "intruders tend to be but not encounters; a Δ that it shares is a change of where the samples are, not an "
        "interaction. Check, ∇ln P from "
        "the kept samples instead of all (kinetic_stress, shear_gravity alone): "
        + "; ".join(
            f"{size} gap > {t}: {k['density_of_kept']['kinetic_stress']:+.3g}, {k['density_of_kept']['shear_gravity']:+.3g}"
            for size, entry in rows
            for t, k in entry["kept"].items()
        )
        + ".",
        "",
        "Median window-minimum gap to the nearest other intruder (grains): "
        + ", ".join(f"{size} {entry['gap_quantiles']['50']:.1f}" for size, entry in record["sizes"].items())
        + ".",
    ]
    near = record["neighbours"]
    if near:
        lines += [
            "",
            f"## Neighbours of the small intruders in the mixed runs ({near['slots']})",
            "",
            "Same run against the intruders of the other mixed run at the same frame index (the same other slots and "
            "sizes; intruders that only share the flow, with no interaction). 'within 1 grain' counts, in the other-run "
            "pairing, also overlapping positions that exclusion forbids in one run; the shells start at a gap of −0.1 "
            "(the DEM's soft contacts) and compare like with like.",
            "",
            "| s/s̄ | pairing | nearest other is 1.6 | 2.1 | 3.4 | a 3.4 within 1 grain | within 2 grains | "
            + " | ".join(f"a 3.4 at gap {shell}" for shell in near["shells"])
            + " | any within 1 grain | of those, nearest is 3.4 | median gap to nearest 3.4 (grains) |",
            "|---|---|---|---|---|---|---|" + "---|" * len(near["shells"]) + "---|---|---|",
        ]
        for size in (f"{s:g}" for s in SMALL):
            for pairing, row in near[size].items():
                shares = row["nearest_is"]
                lines.append(
                    f"| {size} | {pairing} | {shares['1.6']:.0%} | {shares['2.1']:.0%} | {shares['3.4']:.0%} "
                    f"| {row['partner_within_1']:.0%} | {row['partner_within_2']:.0%} | "
                    + " | ".join(f"{row['partner_in_shell'][shell]:.1%}" for shell in near["shells"])
                    + f" | {row['any_within_1']:.0%} "
                    f"| {row['nearest_within_1_is_partner']:.0%} | {row['median_gap_to_partner']:.1f} |"
                )
    lines += findings(record)
    lines.append("")
    return "\n".join(lines)


def resolved_sign(interval: list[float]) -> int:
    """+1 / −1 if the 95 % interval lies above / below 0, else 0."""
    return 1 if interval[0] > 0 else -1 if interval[1] < 0 else 0


def findings(record: dict[str, Any]) -> list[str]:
    """Whether excluding close encounters moves a coefficient beyond its intervals or changes its sign, in sentences from the numbers."""
    lines = ["", "## What it shows", ""]
    rows = list(record["sizes"].items()) + [("pooled", record["pooled"])]
    flips, moved, outside, unresolved, beaten, total = [], [], [], [], 0, 0
    for size, entry in rows:
        a = entry["all"]
        reference = {
            "kinetic_stress": (a["kinetic_stress"]["coefficient"], a["kinetic_stress"]["interval"]),
            "shear_gravity": (a["shear_gravity"]["coefficient"], a["shear_gravity"]["interval"]),
            "pair_kinetic_stress": (a["pair"]["coefficients"][0], a["pair"]["intervals"][0]),
        }
        for threshold, kept in entry["kept"].items():
            now = {
                "kinetic_stress": (kept["kinetic_stress"]["coefficient"], kept["kinetic_stress"]["interval"]),
                "shear_gravity": (kept["shear_gravity"]["coefficient"], kept["shear_gravity"]["interval"]),
                "pair_kinetic_stress": (kept["pair"]["coefficients"][0], kept["pair"]["intervals"][0]),
            }
            total += 1
            beaten += kept["shear_gravity"]["r2"] > kept["kinetic_stress"]["r2"]
            for name, (value, interval) in now.items():
                old, old_interval = reference[name]
                tag = f"{size} gap > {threshold} {name}"
                if resolved_sign(interval) * resolved_sign(old_interval) < 0 or (
                    resolved_sign(old_interval) != 0 and np.sign(value) != np.sign(old)
                ):
                    flips.append(tag)
                if resolved_sign(old_interval) != 0 and resolved_sign(interval) == 0:
                    unresolved.append(f"{tag} ({value:+.3g} {_interval(interval)})")
                if not old_interval[0] <= value <= old_interval[1]:
                    outside.append(tag)
                change = kept["change"][name]["interval"]
                if change[0] > 0 or change[1] < 0:
                    placebo = kept["other_run_filter"]["change"].get(name)
                    also = "" if placebo is None else f"; other-run filter Δ {placebo['change']:+.3g} {_interval(placebo['interval'])}"
                    moved.append(f"{tag} (Δ {kept['change'][name]['change']:+.3g} {_interval(change)}{also})")
    lines.append(
        "- Sign: "
        + ("no coefficient resolved on all samples changes sign on the kept samples" if not flips else "changes sign: " + ", ".join(flips))
        + "; resolved on all samples but not on the kept ones (the interval now contains 0): "
        + (", ".join(unresolved) if unresolved else "none")
        + f". shear_gravity has the higher R² than kinetic_stress in {beaten} of the {total} kept selections."
    )
    lines.append(
        "- Size: kept-sample coefficients outside the all-samples 95 % interval: "
        + (", ".join(outside) if outside else "none")
        + "; change with a paired 95 % interval excluding 0: "
        + (", ".join(moved) if moved else "none")
        + "."
    )
    near = record["neighbours"]
    if near:
        parts = []
        for size in (f"{s:g}" for s in SMALL):
            same, other = near[size]["same run"], near[size]["other run (no interaction)"]
            parts.append(
                f"{size}: nearest other intruder a 3.4 in {same['nearest_is']['3.4']:.0%} of frames (other run {other['nearest_is']['3.4']:.0%}), "
                f"a 3.4 within 1 grain in {same['partner_within_1']:.0%} (other run {other['partner_within_1']:.0%}), within 2 grains "
                f"{same['partner_within_2']:.0%} ({other['partner_within_2']:.0%}); a 3.4 at a gap "
                + ", ".join(
                    f"{shell}: {same['partner_in_shell'][shell]:.1%} (other run {other['partner_in_shell'][shell]:.1%}, ratio "
                    f"{same['partner_in_shell'][shell] / other['partner_in_shell'][shell]:.2f})"
                    for shell in near["shells"]
                )
            )
        lines.append("- Neighbours in the mixed runs: " + "; ".join(parts) + ".")
    return lines


if __name__ == "__main__":
    main()
