"""Out-of-sample predictions of a campaign run: each law, with the coefficients fitted on other geometries.

The campaign cells are uniform along x and periodic in it, so popbal models each as a single column
of the run's 1-s̄ bins (``popbal.KinematicField`` with the DEM's own kinetic stress, solid fraction
and ``measured_shear_rate`` |dū/dz|). The gravity-free cell is periodic in z as well; its column has
walls at z = 0 and H instead. In 1D the periodic steady state carries a constant flux J, which is zero
when the drift over D integrates to zero over a period, as it does for a drift along ∇ of a periodic
profile; the zero-flux state of the walled column is then the periodic one. The laws and their coefficients are those fitted
on the disk-belt cell, GT2 and the chute by ``validation/dem/out_of_sample.py``
(``validation/results/closure_fits.json``); nothing here is fitted to this run. The diffusivity
is the run's own, measured and not a law under test: each size's vertical D from the mean-squared
displacement of its track (:data:`MSD_LAGS`), as ``D = τ tr K / 2`` with one τ
per size (``KineticStressDiffusivity(size_exponent=0)``, τ = D / ⟨tr K/2⟩ over the heights the
intruder visits), so D follows K up the layer.

An intruder's centre stays a radius away from the Couette cell's walls, so each size's column leaves out the bins whose
centre is closer than that to the bottom of the bed or the top wall. Each prediction is popbal's steady
density of one intruder on the column refined 8× in z (the bins'
profiles interpolated by ``reconstructed_field``; ``resolution="field"``, the corrected scheme), with the
L1 difference from the 4× column as its error estimate. The adaptive solver is not used: it would also
split the column along x, whose faces are walls, not the periodic boundary the DEM has, and the
kinetic stress's ∂K_xz/∂z would then press the density onto one of them. It is compared with the DEM
track's height histogram on the run's bins (KL, DEM ‖ model) and a statistic of its heights (the
mean height as a fraction of the gap in the Couette cell; the share of time in the high-shear half,
``|cos 2πz/H| > 1/√2``, in the gravity-free cell); DEM intervals: bootstrap over 30 s blocks. In the
gravity-free cell the gravity laws (shear–gravity, TAG) predict no segregation: the ``none`` row.

Intervals of the predictions (KL and the statistic's RMS miss): 95 % over :data:`PREDICTION_REPLICATES`
resamples of the run's 30 s blocks (all sizes resampled together: their tracks share the run's clock),
with each law evaluated at its fitted coefficient and at both ends of that coefficient's 95 % interval
(``closure_fits.json``); a replicate's interval is the hull of the three, and the resampling bias of the
point value (the mean of the replicates minus the point) is removed, as in ``out_of_sample.py``. The
records of ``predictions_out_of_sample`` have the issue's form ``{closure, fitted_on, predicted, metric,
value, interval}``, with the per-replicate hull ends kept for pooling the seeds
(``validation/dem/verdict.py``).

TAG's laws (``pressure_gravity``, ``buoyancy``) with the chute's B in the walled cells (the Couette
cell b and the controlled-shear cell c, which has b's walls and load and a uniform shear rate): their rate
``B g γ̇ s̄² F / (C g s̄ + p/ρ)`` needs the contact pressure, which here is mostly the top wall's load
(10 N/m). The closures take it as ``top_pressure`` = load / areal density (p/ρ ≈ 3.6 m²/s², against
the layer's weight ≈ 1.6), on top of the lithostatic part; the report compares that pressure with
the DEM's measured contact pressure profile. Fitted on the cells, TAG's B is 0: no segregation.

The tilted chute (d) has no top wall: where the walled cells read the top wall, it reads the **free
surface**. Its run's ``gap`` is the depth to the free surface (the upper edge of the highest bin holding
more than half the fullest bin's solid area, ``popbal.dem.shear_sampling.free_surface``); its column is
the filled bins, with no bins left out at the top (an intruder may stand out of the surface); its lid
load is 0; the gravity laws take the run's tilt; and the lithostatic pressure the measured contact
pressure is compared with is ρ g cos θ ∫ φ dz.

Run: ``python validation/dem/campaign_predict.py b_seed1`` (or ``a_seed1``, ``c_seed1``, ``d_seed1``; seconds).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # validation/: the shared provenance record
sys.path.insert(0, str(Path(__file__).resolve().parent))  # the campaign's block bootstrap
from campaign import GEOMETRIES as CAMPAIGN_CELLS  # noqa: E402
from campaign_reduce import BLOCK, RUNS, TRANSIENT, block_bootstrap  # noqa: E402
from provenance import provenance, with_provenance_line  # noqa: E402

import popbal  # noqa: E402
from popbal.closures import (  # noqa: E402
    BuoyancySegregation,
    KineticStressDiffusivity,
    KineticStressSegregation,
    PressureGravitySegregation,
    SegregationSum,
    ShearGravitySegregation,
    ShearRateGradientSegregation,
)
from popbal.dem.shear import CHUTE, CONTROLLED, COUETTE, KOLMOGOROV  # noqa: E402
from popbal.dem.shear_run import collect  # noqa: E402
from popbal.fields.gravity import STANDARD_GRAVITY  # noqa: E402
from popbal.fields.grid import RectilinearGrid  # noqa: E402
from popbal.fields.reconstruction import reconstructed_field, subdivide_edges  # noqa: E402
from popbal.io.atomic import write_text_atomic  # noqa: E402

RESULTS = Path(__file__).resolve().parents[1] / "results"
FITS = RESULTS / "closure_fits.json"
#: Lags of the mean-squared displacement over which D is read, in frames (0.04 s each): 0.08–0.2 s in
#: the Couette cell, where MSD/2t is flat there; 0.4–1 s in the gravity-free cell, where it still grows at 0.2 s.
MSD_LAGS = {COUETTE: (2, 3, 4, 5), CONTROLLED: (2, 3, 4, 5), CHUTE: (2, 3, 4, 5), KOLMOGOROV: (10, 15, 20, 25)}
#: Refinements in z of the column (coarse, fine): the fine one is the answer, their difference its error.
REFINEMENTS = (4, 8)
#: The laws predicted, with the geometry each coefficient was fitted on.
PREDICTED = (
    ("kinetic_stress_towards_higher", "disk-belt cell"),
    ("kinetic_stress_towards_higher", "GT2 cell"),
    ("kinetic_stress_towards_lower", "chute"),
    ("shear_gravity", "disk-belt cell"),
    ("shear_gravity", "GT2 cell"),
    ("shear_gravity", "chute"),
    ("pressure_gravity", "chute"),
    ("buoyancy", "chute"),
    ("buoyancy+kinetic_stress", "disk-belt cell"),
    ("buoyancy+kinetic_stress", "GT2 cell"),
    ("buoyancy+kinetic_stress", "chute"),
    ("buoyancy+kinematic", "disk-belt cell"),
    ("buoyancy+kinematic", "GT2 cell"),
    ("buoyancy+kinematic", "chute"),
)
#: The laws predicted in the gravity-free cell: without gravity the gravity laws (shear–gravity, TAG)
#: predict no segregation, the ``none`` row, and the sums keep only their second term.
PREDICTED_GRAVITY_FREE = (
    ("kinetic_stress_towards_higher", "disk-belt cell"),
    ("kinetic_stress_towards_higher", "GT2 cell"),
    ("kinetic_stress_towards_lower", "chute"),
    *((law, source) for law, source in PREDICTED if "+" in law),
)
#: Mean shift of the predicted heights from no segregation's below which a law counts as predicting none (fraction of the gap).
SAME_HEIGHT = 0.01
#: The two-term laws (buoyancy plus a second term) and the name of each one's second coefficient.
SUM_LAWS = {"buoyancy+kinetic_stress": "β_K", "buoyancy+kinematic": "B_k"}
#: TAG's laws, predicted with the lid's load as their top pressure.
TAG_LAWS = {"pressure_gravity": PressureGravitySegregation, "buoyancy": BuoyancySegregation}
#: Floor of a predicted bin probability in the KL divergence.
KL_FLOOR = 1e-12
#: Block resamples of the DEM track behind each prediction's interval.
PREDICTION_REPLICATES = 400
#: The verdict's names of the campaign geometries, and of the no-segregation reference.
NONE = "none (uniform density)"
SHEARED_LAYER = "sheared gravity layer"
CONTROLLED_LAYER = "controlled-shear gravity layer"
TILTED_CHUTE = "tilted chute"


@dataclass(frozen=True)
class Geometry:
    """What is predicted and compared in one campaign geometry.

    ``statistic`` maps heights (m) and the cell height or gap (m) to the per-position quantity whose
    mean is compared: the height as a fraction of the gap (Couette; of the depth to the free surface
    in the chute), or whether the position lies in the high-shear half of the Kolmogorov cell,
    ``|cos 2πz/H| > 1/√2`` (gravity-free). ``walls``: a layer under gravity on a bottom wall (walled
    cells and chute), whose heights are not periodic.
    """

    laws: tuple[tuple[str, str], ...]
    statistic_name: str
    statistic: Callable[[np.ndarray, float], np.ndarray]
    walls: bool
    name: str


GEOMETRIES = {
    COUETTE: Geometry(PREDICTED, "mean height / gap", lambda z, h: z / h, True, SHEARED_LAYER),
    CONTROLLED: Geometry(PREDICTED, "mean height / gap", lambda z, h: z / h, True, CONTROLLED_LAYER),
    CHUTE: Geometry(PREDICTED, "mean height / gap", lambda z, h: z / h, True, TILTED_CHUTE),
    KOLMOGOROV: Geometry(
        PREDICTED_GRAVITY_FREE,
        "time in the high-shear half (0.5: none)",
        lambda z, h: (np.abs(np.cos(2 * np.pi * z / h)) > np.sqrt(0.5)).astype(float),
        False,
        KOLMOGOROV,
    ),
}


#: The tilt of the campaign's first chute (d, ``campaign.py``), degrees: a chute of another tilt is named with its tilt.
CHUTE_TILT = CAMPAIGN_CELLS["d"]["tilt"]
#: The lid's load of the campaign's first controlled-shear layer (c), N/m: one under another load is named with its load.
CONTROLLED_LOAD = CAMPAIGN_CELLS["c"]["pressure"]
#: The walls' speed of that layer, m/s: one sheared faster or slower is named with its walls' speed.
CONTROLLED_SPEED = CAMPAIGN_CELLS["c"]["speed"]


def geometry_name(cell: dict) -> str:
    """The verdict's name of a run's geometry: :data:`GEOMETRIES`' name, the tilt of a chute tilted otherwise
    than d, and the lid's load and walls' speed of a controlled-shear layer loaded or sheared otherwise than c.

    >>> geometry_name({"geometry": CHUTE, "tilt": 21.0}), geometry_name({"geometry": CHUTE, "tilt": 20.0})
    ('tilted chute', 'tilted chute at 20°')
    >>> geometry_name({"geometry": CONTROLLED, "pressure": 10.0}), geometry_name({"geometry": CONTROLLED, "pressure": 4.0})
    ('controlled-shear gravity layer', 'controlled-shear gravity layer at 4 N/m')
    >>> geometry_name({"geometry": CONTROLLED, "pressure": 10.0, "speed": 2.7})
    'controlled-shear gravity layer, walls at 2.7 m/s'
    """
    name = GEOMETRIES[cell["geometry"]].name
    if cell["geometry"] == CHUTE and float(cell.get("tilt", CHUTE_TILT)) != CHUTE_TILT:
        return f"{name} at {float(cell['tilt']):g}°"
    if cell["geometry"] == CONTROLLED:
        load, speed = float(cell.get("pressure", CONTROLLED_LOAD)), float(cell.get("speed", CONTROLLED_SPEED))
        name += f" at {load:g} N/m" if load != CONTROLLED_LOAD else ""
        name += f", walls at {speed:g} m/s" if speed != CONTROLLED_SPEED else ""
    return name


def profiles(data: np.lib.npyio.NpzFile, cell: dict) -> dict[str, np.ndarray]:
    """Time-mean bin profiles over the filled bins (more than half the fullest bin's grains).

    The shear rate is ``|dū/dz|`` by centred differences over the neighbouring bins, one-sided within the
    filled bins at an end whose outer neighbour holds no grain in any frame (its ū is NaN; the faster
    controlled-shear layer h leaves the bin under its lid so).
    """
    late = data["times"] > TRANSIENT
    count = np.nanmean(data["bin_count"][late], axis=0)
    filled = np.flatnonzero(count > 0.5 * count.max())  # every bin of the periodic gravity-free cell
    bins = np.arange(filled[0], filled[-1] + 1)
    with warnings.catch_warnings():  # bins above the layer are empty in every frame
        warnings.simplefilter("ignore", RuntimeWarning)
        u = np.nanmean(data["bin_velocity"][late, :, 0], axis=0)
        stress = np.nanmean(data["bin_kinetic_stress"][late], axis=0)
    edges = data["z_edges"]
    z = 0.5 * (edges[1:] + edges[:-1])
    mass = np.nanmean(data["bin_mass"][late], axis=0)
    solid = mass / (cell["areal_density"] * cell["length"] * np.diff(edges))
    # centred differences, one-sided at an end bin whose outer neighbour was empty in every frame (NaN)
    shear_rate = np.abs(np.gradient(u, z))[bins]
    shear_rate = np.where(np.isfinite(shear_rate), shear_rate, np.abs(np.gradient(u[bins], z[bins])))
    return {
        "z_edges": edges[bins[0] : bins[-1] + 2],
        "K": stress[bins],
        "shear_rate": shear_rate,
        "solid_fraction": solid[bins],
    }


def column(profile: dict[str, np.ndarray], length: float, radius: float = 0.0, top: float = math.inf) -> popbal.KinematicField:
    """The run as a single column: DEM kinetic stress, solid fraction and measured shear rate.

    Bins whose centre lies within ``radius`` (m) of the bottom wall's surface (z = 0) or of the
    top wall's surface ``top`` (m) are inactive: an intruder's centre cannot come closer to a wall
    than its radius.
    """
    edges = profile["z_edges"]
    centres = 0.5 * (edges[1:] + edges[:-1])
    reachable = (centres > radius) & (centres < top - radius)
    grid = RectilinearGrid(np.array([0.0, length]), edges, reachable[None, :])
    K = profile["K"][None, :, :]
    return popbal.KinematicField.from_stream_function(
        grid,
        np.zeros((2, grid.shape[1] + 1)),
        K[..., 0],
        K[..., 1],
        K[..., 2],
        solid_fraction=np.clip(profile["solid_fraction"], 1e-3, 1.0)[None, :],
        measured_shear_rate=profile["shear_rate"][None, :],
        metadata={"source": "campaign run, single column"},
    )


def measured_diffusivity(heights: np.ndarray, interval: float, lags: tuple[int, ...]) -> tuple[float, float]:
    """Vertical D of one track, m²/s: the mean of MSD / (2 t) over ``lags`` frames of ``interval`` s.

    Also returns the ratio of MSD / (2 t) at the longest of those lags to that at the shortest (1: flat).
    """
    values = [np.mean((heights[lag:] - heights[:-lag]) ** 2) / (2 * lag * interval) for lag in lags]
    return float(np.mean(values)), float(values[-1] / values[0])


def bin_masses(field: popbal.KinematicField, ratio: float, model: popbal.SegregationModel, edges: np.ndarray) -> tuple[np.ndarray, float]:
    """The steady intruder's probability in each DEM bin, and the L1 change from the coarser column."""
    masses = []
    for factor in REFINEMENTS:
        fine_edges = subdivide_edges(field.grid.z_edges, np.full(field.shape[1], factor))[0]
        refined = reconstructed_field(field, field.grid.x_edges, fine_edges)
        result = popbal.steady_intruder(refined, ratio, model=model, resolution="field", estimate_error=False)
        cell = result.density_xzs[0, :, 0] * np.diff(fine_edges) * float(np.diff(field.grid.x_edges)[0])
        masses.append(np.add.reduceat(cell, np.arange(0, cell.size, factor)))
    fine_cells = masses[-1]
    return fine_cells, float(np.abs(masses[-1] - masses[0]).sum())


def block_draws(times: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
    """Frame indices of :data:`PREDICTION_REPLICATES` resamples of the run's ``BLOCK``-second blocks."""
    blocks = np.floor((times - times[0]) / BLOCK).astype(int)
    members = [np.flatnonzero(blocks == b) for b in np.unique(blocks)]
    return [np.concatenate([members[i] for i in rng.integers(0, len(members), len(members))]) for _ in range(PREDICTION_REPLICATES)]


def kl_divergence(observed: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """KL(observed ‖ mass) of each row of ``observed`` (bin probabilities) against the predicted ``mass``."""
    predicted = np.log(np.maximum(mass, KL_FLOOR))
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(observed > 0, observed * (np.log(observed) - predicted), 0.0)
    return terms.sum(axis=1)


def hull_replicates(values: np.ndarray, point: float) -> list[list[float]]:
    """Per replicate, the lowest and highest of the coefficient variants (rows of ``values``), less the resampling bias.

    The bias is the mean over replicates of the fitted coefficient's value minus the point value.
    """
    bias = float(np.mean(values[0])) - point
    return [(values.min(axis=0) - bias).tolist(), (values.max(axis=0) - bias).tolist()]


def hull_interval(values: np.ndarray, point: float) -> list[float]:
    """95 % interval: the 2.5th percentile of the replicates' lower hull ends and the 97.5th of the upper ones."""
    low, high = hull_replicates(values, point)
    return [float(np.percentile(low, 2.5)), float(np.percentile(high, 97.5))]


def records(rows: list[dict], predicted: str, statistic: str, run: str) -> list[dict]:
    """The predictions in the verdict's form ``{closure, fitted_on, predicted, metric, value, interval}``."""
    out = []
    for row in rows:
        for metric, value, interval, key in (
            ("KL, mean over sizes", row["kl_mean"], row["kl_interval"], "kl"),
            (f"{statistic}: RMS miss over sizes", row["statistic_rms_miss"], row["statistic_rms_miss_interval"], "statistic_rms_miss"),
        ):
            out.append(
                {
                    "closure": NONE if row["law"] == "none" else row["law"],
                    "fitted_on": None if row["law"] == "none" else row["fitted_on"],
                    "predicted": predicted,
                    "in_sample": False,
                    "run": run,
                    "coefficients": [] if row["law"] == "none" else row["coefficient"],
                    "metric": metric,
                    "value": value,
                    "interval": interval,
                    "replicate_hull": [[round(v, 6) for v in end] for end in row["replicates"][key]],
                }
            )
    return out


def lid_pressure(profile: dict[str, np.ndarray], cell: dict, reachable: np.ndarray) -> float:
    """p/ρ at the top of an intruder's column, m²/s²: the lid's load plus the weight of the bins left out above it.

    The load per length over the grains' areal density (``cell["pressure"]``, 0 without a lid), and
    g ∫ φ dz over the column's inactive top bins (those within a radius of the top wall), which
    popbal's lithostatic pressure leaves out.
    """
    edges = profile["z_edges"]
    top_bins = ~reachable & (np.arange(reachable.size) > np.flatnonzero(reachable).max())
    weight = STANDARD_GRAVITY * float(np.sum((profile["solid_fraction"] * np.diff(edges))[top_bins]))
    return float(cell.get("pressure", 0.0)) / cell["areal_density"] + weight


def pressure_check(data: np.lib.npyio.NpzFile, profile: dict[str, np.ndarray], cell: dict) -> dict[str, float]:
    """The DEM's measured contact pressure against the lid load plus the lithostatic weight, over the filled bins.

    The weight is g cos θ ∫ φ dz over every bin above, with the chute's tilt θ (0 in the walled cells). Returns the ratio
    measured / modelled, its range over the bins, and the lid's p/ρ (m²/s²).
    """
    late = data["times"] > TRANSIENT
    edges = data["z_edges"]
    keep = np.isin(0.5 * (edges[1:] + edges[:-1]), 0.5 * (profile["z_edges"][1:] + profile["z_edges"][:-1]))
    with warnings.catch_warnings():  # empty bins above the layer
        warnings.simplefilter("ignore", RuntimeWarning)
        measured = np.nanmean(data["bin_contact_stress"][late][:, :, [0, 2]], axis=(0, 2))[keep] / cell["areal_density"]
    lid = float(cell.get("pressure", 0.0)) / cell["areal_density"]
    # φ dz of every bin, also of the sparse ones above the column (the chute's saltating top), whose weight the column carries
    layer = np.nanmean(data["bin_mass"][late], axis=0) / (cell["areal_density"] * cell["length"])
    normal_gravity = STANDARD_GRAVITY * math.cos(math.radians(cell.get("tilt", 0.0)))
    modelled = lid + normal_gravity * (np.cumsum(layer[::-1])[::-1] - 0.5 * layer)[keep]
    ratio = measured / modelled
    return {"lid_p_over_rho": lid, "ratio_min": float(np.nanmin(ratio)), "ratio_max": float(np.nanmax(ratio))}


def law_model(
    law: str, theta: tuple[float, ...], tau: float, grain: float, top_pressure: float = 0.0, gravity: bool = True, tilt: float = 0.0
) -> popbal.SegregationModel | None:
    """The model of ``law`` at its fitted coefficients ``theta`` (None: no segregation).

    ``top_pressure``: TAG's lid load p/ρ, m²/s². Without ``gravity`` a sum keeps only its second term.
    ``tilt``: inclination of the base, degrees (the chute's; 0 in the walled cells).
    """
    diffusivity = KineticStressDiffusivity(size_exponent=0.0)
    if law in SUM_LAWS:
        return sum_model(law, theta, tau, grain, top_pressure, gravity, diffusivity, tilt)
    (value,) = theta
    if not math.isfinite(value):
        return None
    if law.startswith("kinetic_stress"):
        return popbal.SegregationModel(
            c=value, tau=tau, diffusivity=diffusivity, segregation=KineticStressSegregation(law.rsplit("_", 1)[1])
        )
    if law in TAG_LAWS:
        closure = TAG_LAWS[law](B=value, grain_size=grain, tilt=tilt, top_pressure=top_pressure)
        return popbal.SegregationModel(c=1.0, tau=tau, diffusivity=diffusivity, segregation=closure)
    return popbal.SegregationModel(
        c=1.0, tau=tau, diffusivity=diffusivity, segregation=ShearGravitySegregation(B=value, grain_size=grain, tilt=tilt)
    )


def sum_model(
    law: str,
    theta: tuple[float, ...],
    tau: float,
    grain: float,
    top_pressure: float,
    gravity: bool,
    diffusivity: KineticStressDiffusivity,
    tilt: float = 0.0,
) -> popbal.SegregationModel | None:
    """Buoyancy (B) plus the kinetic-stress term (signed β_K = ±1/c, s) or the kinematic term (B_k ≥ 0), as ``out_of_sample.model_for``."""
    B, second = theta
    terms: list = [BuoyancySegregation(B=B, grain_size=grain, tilt=tilt, top_pressure=top_pressure)] if gravity and B > 0 else []
    c = 1.0
    if law == "buoyancy+kinematic" and second > 0:
        terms.append(ShearRateGradientSegregation(B=second, grain_size=grain))
    elif law == "buoyancy+kinetic_stress" and second != 0:
        terms.append(KineticStressSegregation("higher" if second > 0 else "lower"))
        c = 1.0 / abs(second)
    if not terms:
        return None
    return popbal.SegregationModel(
        c=c,
        tau=tau,
        diffusivity=diffusivity,
        segregation=terms[0] if len(terms) == 1 else SegregationSum(tuple(terms)),
    )


def coefficient_variants(fit: dict | None) -> list[tuple[float, ...]]:
    """The fitted coefficients, then every corner of their 95 % intervals (both ends of one interval for one coefficient)."""
    if fit is None:
        return [(math.inf,)]
    point = tuple(float(v) for v in fit["value"])
    ends = [interval if interval else [value, value] for value, interval in zip(point, fit["interval"])]
    return [point, *(tuple(float(v) for v in corner) for corner in itertools.product(*ends))]


def coefficient_text(row: dict) -> str:
    """The table's coefficient cell: each coefficient with its 95 % interval."""
    if row["law"] == "none":
        return "–"
    names = ("B", SUM_LAWS[row["law"]]) if row["law"] in SUM_LAWS else ("c" if row["law"].startswith("kinetic") else "B",)
    corners = np.array(row["coefficient_interval"])
    return ", ".join(
        f"{name} = {value:.3g} [{corners[:, j].min():.3g}, {corners[:, j].max():.3g}]"
        for j, (name, value) in enumerate(zip(names, row["coefficient"]))
    )


def figure(path: Path, edges: np.ndarray, sizes: list[dict], rows: list[dict]) -> None:
    """DEM height histograms against each law's prediction, one panel per size (PNG, written atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    centres, widths = 0.5 * (edges[1:] + edges[:-1]), np.diff(edges)
    fig, axes = plt.subplots(1, len(sizes), figsize=(3.2 * len(sizes), 4.2), sharey=True)
    for k, (ax, size) in enumerate(zip(axes, sizes)):
        ax.barh(centres, size["histogram"] / widths, height=widths, color="0.8", label="DEM")
        for row in rows:
            ax.plot(row["per_size"][k]["bin_mass"] / widths, centres, label=f"{row['law']} ({row['fitted_on']})")
        ax.set_title(f"s/s̄ = {size['size_ratio']:g}")
        ax.set_xlabel("probability density (per gap)")
        ax.set_xscale("symlog", linthresh=1.0)
    axes[0].set_ylabel("height / gap")
    axes[-1].legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    temporary = path.with_suffix(".tmp.png")
    fig.savefig(temporary, dpi=120)
    plt.close(fig)
    temporary.replace(path)


def directions(profile: dict[str, np.ndarray], geometry: str) -> str:
    """Which way the drivers point in a walled run: the Couette cell's sentence, or the controlled cell's, with its numbers."""
    if geometry == COUETTE:
        return (
            "Here K and γ̇ grow upwards and p downwards (`campaign_reduce.py`), so the direction does not "
            "discriminate between the laws either."
        )
    if geometry == CHUTE:
        shear, kinetic = profile["shear_rate"][2:-2], 0.5 * (profile["K"][2:-2, 0] + profile["K"][2:-2, 2])
        z = 0.5 * (profile["z_edges"][1:] + profile["z_edges"][:-1])[2:-2]
        way = {name: "up" if np.polyfit(z, values, 1)[0] > 0 else "down" for name, values in (("γ̇", shear), ("K", kinetic))}
        return (
            f"Here, on the incline with a free surface, γ̇ grows {way['γ̇']}wards and K {way['K']}wards over the interior "
            "bins while p grows downwards (the layer's weight)."
        )
    shear, kinetic = profile["shear_rate"][2:-2], 0.5 * (profile["K"][2:-2, 0] + profile["K"][2:-2, 2])
    return (
        f"Here the shear rate is held uniform (std/mean {np.std(shear) / np.mean(shear):.2f} over the interior bins) while "
        f"K varies by up to {kinetic.max() / kinetic.min():.2f}× over them and p falls upwards, so a law along ∇γ̇ "
        "predicts no segregation and the others do: this cell tells them apart by direction, not only by magnitude."
    )


def reading(rows: list[dict], sizes: list[dict], drivers: str) -> list[str]:
    """What the table supports and what it does not, with its numbers; ``drivers``: the sentence of :func:`directions`.

    A law *points up* (down) when its predicted mean heights lie on average more than
    :data:`SAME_HEIGHT` of the gap above (below) no segregation's; a DEM size rises (sinks) when its
    interval lies wholly above (below) no segregation's height for that size.
    """
    cells = [r for r in rows if r["fitted_on"] in ("disk-belt cell", "GT2 cell")]
    none = rows[-1]
    reference = np.array([p["statistic"] for p in none["per_size"]])
    chute_sg = next(r for r in rows if r["law"] == "shear_gravity" and r["fitted_on"] == "chute")
    better = [r for r in rows if r["law"] != "none" and r["kl_interval"][1] < none["kl_interval"][0]]
    dem = np.array([s["statistic"] for s in sizes])
    rises = [s["size_ratio"] for s, h in zip(sizes, reference) if s["statistic_interval"][0] > h]
    sinks = [s["size_ratio"] for s, h in zip(sizes, reference) if s["statistic_interval"][1] < h]
    spread = [s["std_height"] for s in sizes]
    flat = [s["msd_flatness"] for s in sizes]
    cell_b = [r["coefficient"][0] for r in cells if r["law"] == "shear_gravity"]
    ratio = float(np.mean(cell_b)) / chute_sg["coefficient"][0]

    def heights(row: dict) -> str:
        values = [p["statistic"] for p in row["per_size"]]
        return f"{min(values):.2f}–{max(values):.2f}"

    def direction(row: dict) -> str:
        shift = float(np.mean(np.array([p["statistic"] for p in row["per_size"]]) - reference))
        return "up" if shift > SAME_HEIGHT else "down" if shift < -SAME_HEIGHT else "none"

    def listed(group: list[dict]) -> str:
        return "; ".join(f"{r['law']} ({r['fitted_on']}, {heights(r)})" for r in group) or "none"

    laws = [r for r in rows if r["law"] != "none"]
    groups = {d: [r for r in laws if direction(r) == d] for d in ("up", "down", "none")}
    dem_text = (
        f"The DEM's intruders sit at mean heights {dem.min():.2f}–{dem.max():.2f} of the gap against "
        f"{reference.min():.2f}–{reference.max():.2f} without segregation: "
        + (f"{', '.join(f'{r:g}' for r in rises)} above it beyond their intervals" if rises else "no size above it beyond its interval")
        + (f", {', '.join(f'{r:g}' for r in sinks)} below" if sinks else "")
        + (
            f"; the spread narrows with size (std {spread[0]:.2f} → {spread[-1]:.2f} of the gap)"
            if spread[-1] < spread[0]
            else f"; std {min(spread):.2f}–{max(spread):.2f} of the gap"
        )
    )
    transfer = [r for r in better if r in cells]
    carried = (
        "Fitted on a belt cell and below no segregation's KL here: "
        + ", ".join(f"{r['law']} ({r['fitted_on']})" for r in transfer)
        + "; the others' magnitudes do not carry over with this run's measured D."
        if transfer
        else "No law fitted on a belt cell beats no segregation here: the cells' magnitudes do not carry over with this run's measured D."
    )
    return [
        "**Reading.** "
        + dem_text
        + f". Predicted mean heights (law, fitted on, range over sizes), pointing up: {listed(groups['up'])}. Pointing down: "
        f"{listed(groups['down'])}. Within {SAME_HEIGHT:g} of no segregation: {listed(groups['none'])}. "
        "Below no segregation's KL beyond the intervals: "
        + (
            "; ".join(
                f"{r['law']} fitted on the {r['fitted_on']} (KL {r['kl_mean']:.2f} [{r['kl_interval'][0]:.2f}, {r['kl_interval'][1]:.2f}])"
                for r in better
            )
            if better
            else "none"
        )
        + f" (no segregation {none['kl_mean']:.2f} [{none['kl_interval'][0]:.2f}, {none['kl_interval'][1]:.2f}]).",
        "",
        "**What this does not show.** A fit to histograms fixes the ratio of drift to diffusivity. The cells' "
        "diffusivities came from the plateau of the velocity autocorrelation, an upper bound (the running integral "
        "still falls at 1 s); this run's from the mean-squared displacement "
        f"(MSD/2t changes by a factor {min(flat):.2f}–{max(flat):.2f} from 0.08 to 0.2 s). If the cells' τ is X times "
        f"too large, so are their B and 1/c; the chute's B, {ratio:.0f}× below the cells', comes closest. "
        + carried
        + " The run does not tell whether a law or the cells' D is at fault where one fails, "
        "and one seed with one track per size is a first look. " + drivers,
    ]


def reading_gravity_free(rows: list[dict], sizes: list[dict], correlation: float) -> list[str]:
    """What the gravity-free table supports and what it does not, with its numbers."""
    dem = [s["statistic"] for s in sizes]
    low = [s["statistic_interval"][0] for s in sizes]
    none = rows[-1]
    higher = [r for r in rows if r["law"] == "kinetic_stress_towards_higher"]
    best = min(higher, key=lambda r: r["kl_mean"])
    predicted = [p["statistic"] for p in best["per_size"]]
    flat = [s["msd_flatness"] for s in sizes]
    return [
        f"**Reading.** Without gravity the intruders {'segregate' if min(low) > 0.5 else 'do not all segregate detectably'}: "
        "they spend "
        f"{min(dem):.2f}–{max(dem):.2f} of their time "
        f"in the high-shear half (0.5 without segregation; the lower ends of the intervals {min(low):.2f}–{max(low):.2f}). "
        "The gravity laws (shear–gravity, TAG) predict none here"
        + (", so a law with gravity as its only driver is contradicted by this run. " if min(low) > 0.5 else ". ")
        + "The kinetic-stress law towards higher K, with the coefficient fitted on the "
        f"{best['fitted_on']} (c = {best['coefficient'][0]:.3g} 1/s), points the same way and predicts "
        f"{min(predicted):.2f}–{max(predicted):.2f} (KL {best['kl_mean']:.2f} against no segregation's {none['kl_mean']:.2f}); "
        "towards lower K (the chute's fit) it points the wrong way.",
        "",
        "**What this does not show.** The kinetic pressure and the shear rate of this cell's profile correlate "
        f"at r = {correlation:+.2f}: they are {'collinear' if abs(correlation) > 0.9 else 'not collinear'}, so this run "
        "cannot tell a law towards higher K from one towards higher shear rate; only gravity is separated. MSD/2t "
        f"still grows by {min(flat):.2f}–{max(flat):.2f}× between the lags D is read at, so D may be underestimated, and "
        "a larger D weakens every predicted segregation. One seed and one track per size: a first look.",
    ]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="a campaign run under validation/dem/runs/campaign, e.g. b_seed1")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    cell = json.loads((RUNS / args.run / "state.json").read_text(encoding="utf-8"))["cell"]
    geometry = GEOMETRIES[cell["geometry"]]
    cell_is_gravity_free = cell["geometry"] == KOLMOGOROV
    data = np.load(collect(RUNS / args.run))
    fits = json.loads(FITS.read_text(encoding="utf-8"))["fitted_coefficients"]
    profile = profiles(data, cell)
    field = column(profile, cell["length"])
    edges = profile["z_edges"]
    late = data["times"] > TRANSIENT
    # the Couette cell's gap between the walls' surfaces, or the height of the periodic cell
    gap = float(np.nanmean(data["gap"][late])) if geometry.walls else float(edges[-1] - edges[0])
    times = data["times"][late]
    rng = np.random.default_rng(1)
    pressure = field.kinetic_pressure[0]
    sizes, clipped = [], []
    for k, ratio in enumerate(data["intruder_ratios"]):
        unwrapped = data["intruder_positions"][late, k, 1]
        heights = unwrapped if geometry.walls else np.mod(unwrapped - edges[0], gap) + edges[0]
        clipped.append(np.clip(heights, edges[0], edges[-1]))
        histogram = np.histogram(clipped[-1], edges)[0] / heights.size
        interval = float(np.median(np.diff(times)))
        diffusivity, flatness = measured_diffusivity(unwrapped, interval, MSD_LAGS[cell["geometry"]])
        sampled = float(np.sum(histogram * pressure))
        statistic = geometry.statistic(heights, gap)
        sizes.append(
            {
                "size_ratio": float(ratio),
                "statistic": float(statistic.mean()),
                "statistic_interval": list(block_bootstrap(statistic, times, rng)),
                "std_height": float(heights.std() / gap),
                "histogram": histogram,
                "diffusivity": diffusivity,
                "msd_flatness": flatness,
                "tau": diffusivity / sampled,
            }
        )
    draws = block_draws(times, rng)
    replicate_histograms = [np.array([np.histogram(h[d], edges)[0] / d.size for d in draws]) for h in clipped]
    replicate_statistics = np.array([[geometry.statistic(h[d], gap).mean() for d in draws] for h in clipped])
    centres = 0.5 * (edges[1:] + edges[:-1])
    rows = []
    for law, source in (*geometry.laws, ("none", "-")):
        fit = fits[law][source] if law != "none" else None
        variants = coefficient_variants(fit)
        per_size, kl_variants, statistic_variants = [], [], []
        for k, size in enumerate(sizes):
            # popbal's z = 0 is the bottom wall's surface; the top wall's surface is d/2 above the gap's end (the
            # chute's free surface bounds no centre: an intruder may stand out of it)
            radius, top = (0.5 * size["size_ratio"] * cell["diameter"], gap + 0.5 * cell["diameter"]) if geometry.walls else (0.0, math.inf)
            if cell["geometry"] == CHUTE:
                top = math.inf
            reachable = column(profile, cell["length"], radius, top)
            lid = lid_pressure(profile, cell, reachable.mask[0])
            masses, estimates = [], []
            for coefficient in variants:
                model = (
                    None
                    if law == "none"
                    else law_model(law, coefficient, size["tau"], cell["diameter"], lid, not cell_is_gravity_free, cell.get("tilt", 0.0))
                )
                if model is None:
                    mass = np.where(reachable.mask[0], np.diff(edges), 0.0)
                    mass, estimate = mass / mass.sum(), 0.0
                else:
                    mass, estimate = bin_masses(reachable, size["size_ratio"], model, edges)
                masses.append(mass)
                estimates.append(estimate)
            kl_variants.append([kl_divergence(replicate_histograms[k], mass) for mass in masses])
            statistic_variants.append([float(np.sum(mass * geometry.statistic(centres, gap))) for mass in masses])
            per_size.append(
                {
                    "size_ratio": size["size_ratio"],
                    "kl": float(kl_divergence(size["histogram"][None, :], masses[0])[0]),
                    "statistic": statistic_variants[-1][0],
                    "statistic_at_coefficient_interval": statistic_variants[-1][1:],
                    "l1_error_estimate": max(estimates),
                    "bin_mass": masses[0],
                }
            )
        kl = np.mean(kl_variants, axis=0)  # variants × replicates, mean over sizes
        model_statistics = np.array(statistic_variants).T  # variants × sizes
        misses = np.sqrt(np.mean((model_statistics[:, :, None] - replicate_statistics[None]) ** 2, axis=1))
        kl_point = float(np.mean([p["kl"] for p in per_size]))
        miss_point = float(np.sqrt(np.mean([(p["statistic"] - s["statistic"]) ** 2 for p, s in zip(per_size, sizes)])))
        rows.append(
            {
                "law": law,
                "fitted_on": source,
                "coefficient": list(variants[0]),
                "coefficient_interval": [list(v) for v in variants[1:]],
                "kl_mean": kl_point,
                "kl_interval": hull_interval(kl, kl_point),
                "statistic_rms_miss": miss_point,
                "statistic_rms_miss_interval": hull_interval(misses, miss_point),
                "replicates": {"kl": hull_replicates(kl, kl_point), "statistic_rms_miss": hull_replicates(misses, miss_point)},
                "per_size": per_size,
            }
        )
    figure(RESULTS / f"dem_campaign_predict_{args.run}.png", edges / gap, sizes, rows)
    predicted = records(rows, geometry_name(cell), geometry.statistic_name.split(" (")[0], args.run)
    for row in rows:
        row.pop("replicates")
        for p in row["per_size"]:
            p.pop("bin_mass")
    elapsed = time.perf_counter() - start
    record = provenance(__file__)
    lags = [lag * interval for lag in MSD_LAGS[cell["geometry"]]]
    summary = {
        "run": args.run,
        "statistic": geometry.statistic_name,
        "gap_or_height_m": gap,
        "bins": int(edges.size - 1),
        "sizes": [{k: v for k, v in s.items() if k != "histogram"} for s in sizes],
        "contact_pressure_check": pressure_check(data, profile, cell) if geometry.walls else None,
        "predictions": rows,
        "predictions_out_of_sample": predicted,
        "driver_correlation_kinetic_pressure_shear_rate": float(np.corrcoef(field.kinetic_pressure[0], field.shear_rate[0])[0, 1]),
        "wall_time_s": elapsed,
        "provenance": record,
    }
    write_text_atomic(RESULTS / f"dem_campaign_predict_{args.run}.json", json.dumps(summary) + "\n")
    lines = [
        f"# Campaign run {args.run}: the laws out of sample",
        "",
        f"Written by `python validation/dem/campaign_predict.py {args.run}` in {elapsed:.0f} s (method in its docstring). "
        f"Single column of {edges.size - 1} bins of the DEM's time-mean profiles; "
        f"{'gap' if geometry.walls else 'height'} {gap * 1e3:.1f} mm; coefficients "
        f"from `closure_fits.json`, none fitted here. One seed, one track per size: the DEM intervals "
        f"(bootstrap over {BLOCK:g} s blocks) are a first look. Prediction intervals: {PREDICTION_REPLICATES} "
        "block resamples, each law at its coefficient and at both ends of the coefficient's interval (the hull).",
        "",
        f"Measured diffusivity (vertical MSD, lags {lags[0]:.2f}–{lags[-1]:.2f} s) and the τ it gives with D = τ tr K/2:",
        "",
        f"| s/s̄ | D (m²/s) | MSD/2t at {lags[-1]:.2f} s over that at {lags[0]:.2f} s | τ (ms) | DEM: {geometry.statistic_name} [95 %] | DEM std of the height |",
        "|---|---|---|---|---|---|",
        *[
            f"| {s['size_ratio']:g} | {s['diffusivity']:.3g} | {s['msd_flatness']:.2f} | {s['tau'] * 1e3:.2f} | {s['statistic']:.3f} "
            f"[{s['statistic_interval'][0]:.3f}, {s['statistic_interval'][1]:.3f}] | {s['std_height']:.3f} |"
            for s in sizes
        ],
        "",
        f"| law | fitted on | coefficient [95 %] | KL (DEM ‖ model), mean over sizes [95 %] | RMS miss of the {geometry.statistic_name.split(' (')[0]} [95 %] | "
        + " | ".join(f"{s['size_ratio']:g}" for s in sizes)
        + " |",
        "|---|---|---|---|---|" + "---|" * len(sizes),
    ]
    for row in rows:
        coefficient = coefficient_text(row)
        kl, miss = row["kl_interval"], row["statistic_rms_miss_interval"]
        lines.append(
            f"| {row['law']} | {row['fitted_on']} | {coefficient} | {row['kl_mean']:.3f} [{kl[0]:.3f}, {kl[1]:.3f}] | "
            f"{row['statistic_rms_miss']:.3f} [{miss[0]:.3f}, {miss[1]:.3f}] | "
            + " | ".join(f"{p['statistic']:.3f}" for p in row["per_size"])
            + " |"
        )
    best = min(rows, key=lambda r: r["kl_mean"])
    lines += [
        "",
        f"![DEM heights against the predictions](dem_campaign_predict_{args.run}.png)",
        "",
        f"Lowest KL: {best['law']} fitted on {best['fitted_on']} ({best['kl_mean']:.3f}; no segregation "
        f"{rows[-1]['kl_mean']:.3f}). L1 change of the densities between the 4× and 8× columns (their error "
        "estimate): at most "
        f"{max(p['l1_error_estimate'] for r in rows for p in r['per_size']):.2g}.",
    ]
    if geometry.walls:
        check = summary["contact_pressure_check"]
        lines += [
            "",
            f"TAG's pressure: the lid's load over the areal density, p/ρ = {check['lid_p_over_rho']:.2f} m²/s², plus the lithostatic "
            f"weight of the layer; the DEM's measured contact pressure is {check['ratio_min']:.2f}–{check['ratio_max']:.2f} times "
            "that over the column's bins.",
            "",
            *reading(rows, sizes, directions(profile, cell["geometry"])),
        ]
    else:
        lines += ["", *reading_gravity_free(rows, sizes, summary["driver_correlation_kinetic_pressure_shear_rate"])]
    write_text_atomic(RESULTS / f"dem_campaign_predict_{args.run}.md", with_provenance_line("\n".join(lines) + "\n", record))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
