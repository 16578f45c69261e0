"""The segregation velocity measured directly from the stored DEM intruder tracks (issue 12, item 1).

    python validation/dem/segregation.py        # ≈ 1 min

Reads ``validation/dem/runs/field.npz`` (the kinematics) and the intruder runs
``s*.npz``, and writes ``validation/results/dem_segregation.{md,json}`` and
``dem_segregation_residuals.png``.

Method (:mod:`popbal.dem.velocity_study` for the reductions of the tracks,
:mod:`popbal.fitting.velocity_fits` for the fits, on :mod:`popbal.dem.segregation`;
this script sets the study up and writes its record): centred-difference velocities of the
tracks at several lags, minus ū of the field at the intruder's cell, averaged
on blocks of 3 × 3 cells (12 mm, 1.8 grains); the probability-current term
D∇ln P is added back with D = f τ p_k and τ measured from the velocity
autocorrelation; the result is regressed through the origin on each
candidate closure (one coefficient, sign free) on the bed's interior blocks,
with and without the surface layer. Intervals: 95 % block bootstrap
(resampling 10 s stretches of the tracks) and the spread between the runs
(seeds) of a size. Each size draws its resamples from a generator of its own
(seeded with the size), so adding a size leaves the others' intervals as they were.
"""

from __future__ import annotations

import json
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from popbal.dem import load_run  # noqa: E402
from popbal.dem.run_tracks import tracks_by_size  # noqa: E402
from popbal.dem.segregation import FORMS  # noqa: E402
from popbal.dem.velocity_study import SizePart, VelocitySetup, lag_samples, observe_blocks, run_setup, size_part, track_diffusivity  # noqa: E402
from popbal.fitting.velocity_fits import fit_blocks, fits_with_intervals, pair_name  # noqa: E402
from popbal.io.atomic import write_text_atomic  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # validation/: the shared provenance record
from provenance import provenance, with_provenance_line  # noqa: E402

HERE = Path(__file__).resolve().parent
RESULTS = HERE.parent / "results"
RUNS = HERE / "runs"
#: Cells per block side (3 × 4 mm = 12 mm ≈ 1.8 grains).
BLOCK = 3
#: Lags of the centred differences, frames of 0.02 s.
LAGS = (1, 2, 5, 10, 25)
#: The lag the results are quoted at, frames (0.1 s: several velocity correlation times).
MAIN_LAG = 5
#: Largest lag of the velocity autocorrelation, frames (1 s).
VACF_FRAMES = 50
#: Length of the bootstrap units, s.
UNIT = 10.0
N_BOOT = 200
#: Surface layer left out of the "no surface" variant: blocks within this many grains of the free surface.
SURFACE_GRAINS = 2.0
#: Seed of the bootstrap generators (one per size, and one for the pooled fits).
BOOTSTRAP_SEED = 12
#: The two forms fitted together (kinetic stress with ρ̄, and gravity with the shear rate).
COMBINED = ("density_weighted", "shear_gravity")


def load_tracks() -> dict[float, list[tuple[str, np.ndarray]]]:
    """Intruder tracks of every stored run, grouped by size ratio."""
    paths = sorted(RUNS.glob("s*.npz"))
    return tracks_by_size([load_run(path) for path in paths], [path.stem for path in paths])


def main() -> None:
    start = time.perf_counter()
    field_run = load_run(RUNS / "field.npz")
    setup = run_setup([field_run], block=BLOCK, surface_grains=SURFACE_GRAINS)
    interval = float(field_run.provenance["sample_interval"])
    tracks = load_tracks()

    sizes: dict[str, Any] = {}
    pooled_parts: dict[int, list[SizePart]] = {lag: [] for lag in LAGS}
    for ratio, runs in sorted(tracks.items()):
        rng = np.random.default_rng([BOOTSTRAP_SEED, round(100 * ratio)])
        names = [name for name, _ in runs]
        arrays = [positions for _, positions in runs]
        # diffusivity from the velocity autocorrelation at the shortest lag
        samples1, values1 = lag_samples(setup, arrays, interval, 1, UNIT)
        diffusion = track_diffusivity(setup, samples1, values1, ratio, interval, VACF_FRAMES)
        entry: dict[str, Any] = {
            "runs": names,
            "intruder_seconds": float(sum(a.shape[0] * a.shape[1] for a in arrays) * interval),
            "velocity_correlation_time": diffusion.correlation_time.tolist(),
            "diffusivity": diffusion.diffusivity.tolist(),
            "diffusivity_running_0.2s_0.5s_1s": diffusion.running[[10, 25, 50]].tolist(),
            "path_mean_kinetic_pressure": diffusion.path_mean_kinetic_pressure,
            "tau": diffusion.tau,
            "lags": {},
        }
        for lag in LAGS:
            samples, values = (samples1, values1) if lag == 1 else lag_samples(setup, arrays, interval, lag, UNIT)
            part = size_part(setup, samples, values, ratio, diffusion.tau)
            pooled_parts[lag].append(part)
            entry["lags"][lag] = _fits([part], setup, rng, intervals=lag == MAIN_LAG)
        entry["resolved"] = is_resolved(entry["lags"][MAIN_LAG]["interior"])
        sizes[f"{ratio:g}"] = entry
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    pooled = {lag: _fits(parts, setup, rng, intervals=lag == MAIN_LAG) for lag, parts in pooled_parts.items()}
    residual_figure(pooled_parts[MAIN_LAG], setup, pooled[MAIN_LAG])
    record = {
        "command": " ".join(["python validation/dem/segregation.py", shlex.join(sys.argv[1:])]).strip(),
        "block_size": BLOCK * float(np.diff(setup.field.grid.x_edges)[0]),
        "lags": [lag * interval for lag in LAGS],
        "main_lag": MAIN_LAG * interval,
        "unit_duration": UNIT,
        "n_bootstrap": N_BOOT,
        "sizes": sizes,
        "pooled": pooled,
        "pooled_per_run": "the g-th run of every size together (g = 0: the first of each size's runs by name)",
        "wall_time": time.perf_counter() - start,
        "provenance": provenance(__file__),
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_text_atomic(RESULTS / "dem_segregation.json", json.dumps(record, indent=2) + "\n")
    write_text_atomic(RESULTS / "dem_segregation.md", with_provenance_line(markdown(record, interval), record["provenance"]))
    print(f"wrote {RESULTS / 'dem_segregation.md'} in {record['wall_time']:.0f} s")


def is_resolved(fits: dict[str, Any]) -> bool:
    """Whether a size's segregation is resolved: the bootstrap interval of every form excludes 0."""
    return all(fits[name]["interval"][0] * fits[name]["interval"][1] > 0 for name in FORMS)


def _fits(parts: list[SizePart], setup: VelocitySetup, rng: np.random.Generator, *, intervals: bool) -> dict[str, Any]:
    """The record of every block mask: each form fitted to û_obs (D = f τ p_k) and jointly with ∇ln P to w − ū (D free),
    the two COMBINED forms together; with ``intervals`` the block bootstrap and each run (seed) alone."""
    result: dict[str, Any] = {}
    for variant, mask in setup.masks.items():
        if intervals:
            found = fits_with_intervals(
                lambda weights: observe_blocks(parts, weights, setup),
                [part.sums.unit_group for part in parts],
                mask,
                rng,
                N_BOOT,
                pairs=[COMBINED],
            )
            fits = found.fits
        else:
            fits = fit_blocks(observe_blocks(parts, [None] * len(parts), setup), mask, [COMBINED])
        both = fits.pairs[pair_name(COMBINED)]
        record: dict[str, Any] = {
            "mean_observed": fits.mean_observed.tolist(),
            "combined": {"coefficients": both.coefficients.tolist(), "r2": both.r2, "r2_uncentred": both.r2_uncentred},
        }
        for name, fit in fits.forms.items():
            record[name] = {
                "coefficient": fit.coefficient,
                "r2": fit.r2,
                "r2_uncentred": fit.r2_uncentred,
                "n_blocks": fit.n_blocks,
                "joint_coefficient": fit.joint_coefficient,
                "joint_minus_D": fit.joint_minus_D,
                "joint_r2": fit.joint_r2,
            }
        if intervals:
            for name in FORMS:
                record[name]["interval"] = found.interval(name)
            record["combined"]["intervals"] = found.pair_intervals(COMBINED)
            # run g of every part (size) alone: for one size its seed, pooled the g-th runs of all sizes
            for name in FORMS:
                record[name]["per_run"] = [run.forms[name].coefficient for run in found.per_run]
        result[variant] = record
    return result


def residual_figure(parts: list[SizePart], setup: VelocitySetup, pooled: dict[str, Any]) -> None:
    """Residual û_obs − β F of the pooled fits of two forms (columns), per size (rows), on the interior blocks."""
    mask, x_edges, z_edges = setup.masks["interior"], setup.x_edges, setup.z_edges
    fig, axes = plt.subplots(len(parts), len(COMBINED), figsize=(15, 2.2 * len(parts)), sharex=True, squeeze=False)
    xc = 0.5 * (x_edges[1:] + x_edges[:-1]) * 1e3
    zc = 0.5 * (z_edges[1:] + z_edges[:-1]) * 1e3
    gx, gz = np.meshgrid(xc, zc, indexing="ij")
    for column, name in enumerate(COMBINED):
        beta = pooled["interior"][name]["coefficient"]
        for ax, part in zip(axes[:, column], parts):
            blocks = observe_blocks([part], [None], setup)
            residual = blocks.target - beta * blocks.feature(name)
            shape = part.sums.shape
            good = mask.ravel() & (blocks.count >= 50)
            magnitude = np.where(good, np.hypot(*residual.T), np.nan).reshape(shape)
            image = ax.pcolormesh(x_edges * 1e3, z_edges * 1e3, magnitude.T * 1e3, cmap="viridis", vmin=0, vmax=20)
            rx = np.where(good, residual[:, 0], np.nan).reshape(shape)
            rz = np.where(good, residual[:, 1], np.nan).reshape(shape)
            ax.quiver(gx, gz, rx, rz, color="w", scale=0.3, width=0.002)
            ax.set_aspect("equal")
            ax.set_ylabel("z (mm)")
            ax.set_title(f"s/s̄ = {part.ratio:g}: û_obs − β F, {name}, β = {beta:+.3g}", fontsize=9)
            fig.colorbar(image, ax=ax, label="|residual| (mm/s)", fraction=0.02)
        axes[-1, column].set_xlabel("x (mm)")
    fig.tight_layout()
    fig.savefig(RESULTS / "dem_segregation_residuals.png", dpi=100)
    plt.close(fig)


UNITS = {"kinetic_stress": "s", "density_weighted": "s", "shear_gravity": "–", "pressure_gravity": "–"}


def markdown(record: dict[str, Any], interval: float) -> str:
    lag = MAIN_LAG
    lines = [
        "# The segregation velocity measured in the DEM cell",
        "",
        f"Written by `{record['command']}` in {record['wall_time']:.0f} s. Method: "
        "`popbal.dem.segregation` and the docstring of `validation/dem/segregation.py`.",
        f"Blocks of {record['block_size'] * 1e3:.0f} mm; centred differences at lag "
        f"{record['main_lag']:.2f} s unless stated; intervals: 95 % block bootstrap "
        f"({record['n_bootstrap']} resamples of {record['unit_duration']:.0f} s stretches of the tracks) "
        "and the coefficient of each run alone (seed to seed; pooled: the first runs of every size together, then the second runs).",
        "",
        "Forms (one coefficient β each, sign free): `kinetic_stress` (1 − f)∇·K; "
        "`density_weighted` (1 − f)∇·(φK)/φ (φ the coverage); `shear_gravity` "
        "γ̇ s̄ ln(s/s̄)(−ĝ) (Fan et al. 2014; Schlick et al. 2015); `pressure_gravity` "
        "g γ̇ s̄² ln(s/s̄)/(C g s̄ + p/ρ)(−ĝ), C = 0.2 (Trewhela, Ancey & Gray 2021). "
        "For the first two β = +1/c is the seed's literal sign (large → higher K), −1/c popbal's.",
        "",
        "## Diffusivity and τ (velocity autocorrelation, lag-1 velocities minus the block mean)",
        "",
        "| s/s̄ | intruder-s | τ_v x, z (s) | D_xx, D_zz (m²/s, plateau) | running D_xx at 0.2, 0.5, 1 s | ⟨p_k⟩ path (m²/s²) | τ = D/(f p_k) (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for size, entry in record["sizes"].items():
        tv = entry["velocity_correlation_time"]
        d = entry["diffusivity"]
        run = entry["diffusivity_running_0.2s_0.5s_1s"]
        lines.append(
            f"| {size} | {entry['intruder_seconds']:.0f} | {tv[0]:.3f}, {tv[1]:.3f} | {d[0]:.2e}, {d[1]:.2e} | "
            f"{run[0][0]:.2e}, {run[1][0]:.2e}, {run[2][0]:.2e} | {entry['path_mean_kinetic_pressure']:.2e} | {entry['tau']:.3f} |"
        )
    ratios = np.array([float(size) for size in record["sizes"]])
    d_iso = np.array([np.mean(entry["diffusivity"]) for entry in record["sizes"].values()])
    exponent = float(np.polyfit(np.log(1 / ratios), np.log(d_iso), 1)[0])
    anisotropy = [entry["diffusivity"][0] / entry["diffusivity"][1] for entry in record["sizes"].values()]
    lines += [
        "",
        f"A power law D ∝ f^a through the {len(ratios)} sizes has a = {exponent:.2f} (`D = f τ p_k` with one τ needs a = 1); "
        "D_xx / D_zz = " + ", ".join(f"{value:.1f}" for value in anisotropy) + ".",
    ]
    for variant, title in (
        ("interior", "interior blocks"),
        ("no_surface", f"interior blocks below the surface layer ({SURFACE_GRAINS:g} grains)"),
    ):
        lines += [
            "",
            f"## Coefficients on the {title}, lag {lag * interval:.2f} s",
            "",
            "| s/s̄ | form | β | 95 % bootstrap | per run | 1/β (1/s) | R² centred | R² uncentred | β with D free | −D fitted (m²/s) | R² (D free) |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for size, entry in list(record["sizes"].items()) + [("pooled", None)]:
            fits = (entry["lags"][lag] if entry else record["pooled"][lag])[variant]
            for name in FORMS:
                fit = fits[name]
                interval_text = "[{:+.3g}, {:+.3g}]".format(*fit["interval"]) if "interval" in fit else ""
                per_run = ", ".join(f"{b:+.3g}" for b in fit.get("per_run", []))
                inverse = f"{1 / fit['coefficient']:+.3g}" if UNITS[name] == "s" else ""
                lines.append(
                    f"| {size} | {name} | {fit['coefficient']:+.3g} {UNITS[name]} | {interval_text} | {per_run} | {inverse} | "
                    f"{fit['r2']:.3f} | {fit['r2_uncentred']:.3f} | {fit['joint_coefficient']:+.3g} | {fit['joint_minus_D']:+.2e} | {fit['joint_r2']:.3f} |"
                )
    lines += [
        "",
        f"Two forms together, {COMBINED[0]} + {COMBINED[1]} (interior, lag {lag * interval:.2f} s): "
        + "; ".join(
            "{}: β = {:+.3g} s {}, {:+.3g} {}, R² {:.3f} (uncentred {:.3f})".format(
                size,
                fits["combined"]["coefficients"][0],
                "[{:+.3g}, {:+.3g}]".format(*fits["combined"]["intervals"][0]),
                fits["combined"]["coefficients"][1],
                "[{:+.3g}, {:+.3g}]".format(*fits["combined"]["intervals"][1]),
                fits["combined"]["r2"],
                fits["combined"]["r2_uncentred"],
            )
            for size, fits in [(s, e["lags"][lag]["interior"]) for s, e in record["sizes"].items()]
            + [("pooled", record["pooled"][lag]["interior"])]
        )
        + ".",
        "",
        "Sample-weighted mean of û_obs over the interior blocks (mm/s, x and z), lag "
        f"{lag * interval:.2f} s: "
        + "; ".join(
            f"{size}: ({entry['lags'][lag]['interior']['mean_observed'][0] * 1e3:+.1f}, "
            f"{entry['lags'][lag]['interior']['mean_observed'][1] * 1e3:+.1f})"
            for size, entry in record["sizes"].items()
        )
        + ". Gravity points along (sin θ, −cos θ) = (+0.50, −0.87).",
        "",
        "## Lag independence (interior blocks, β of each form at each lag)",
        "",
        "| s/s̄ | form | " + " | ".join(f"{lag_ * interval:.2f} s" for lag_ in LAGS) + " |",
        "|---|---|" + "---|" * len(LAGS),
    ]
    for size, entry in list(record["sizes"].items()) + [("pooled", None)]:
        for name in FORMS:
            values = [(entry["lags"][lag_] if entry else record["pooled"][lag_])["interior"][name]["coefficient"] for lag_ in LAGS]
            lines.append(f"| {size} | {name} | " + " | ".join(f"{v:+.3g}" for v in values) + " |")
    resolved = [size for size, entry in record["sizes"].items() if entry["resolved"]]
    lag_change = {
        k: max(
            abs(
                record["sizes"][size]["lags"][k]["interior"][name]["coefficient"]
                / record["sizes"][size]["lags"][LAGS[0]]["interior"][name]["coefficient"]
                - 1
            )
            for size in resolved
            for name in FORMS
        )
        for k in LAGS[1:]
    }
    surface_change = max(
        abs(
            record["sizes"][size]["lags"][lag]["no_surface"][name]["coefficient"]
            / record["sizes"][size]["lags"][lag]["interior"][name]["coefficient"]
            - 1
        )
        for size in resolved
        for name in FORMS
    )
    lines += [
        "",
        "Resolved sizes (the 95 % interval of every form excludes 0): " + ", ".join(resolved) + ". "
        f"Largest relative change of a coefficient (resolved sizes, all forms) from the lag "
        f"{LAGS[0] * interval:.2f} s: "
        + ", ".join(f"{change:.1%} at {k * interval:.2f} s" for k, change in lag_change.items())
        + f". Leaving out the surface layer changes a coefficient by at most {surface_change:.1%}.",
        "",
        "Residual maps of the pooled density_weighted and shear_gravity fits: `dem_segregation_residuals.png`.",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
