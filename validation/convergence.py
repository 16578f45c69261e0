"""Euler–Lagrange convergence study (issue 3): writes ``validation/results/convergence.md`` and its plots.

Run ``python validation/convergence.py`` (about 15 minutes on 2 cores).

(a) Eulerian self-convergence: steady ``fick`` densities of the five paper sizes
    on 124 × 25 … 992 × 200 cells, aggregated onto the 124 × 25 cells; the L1
    change between successive grids and the observed order, at the paper's
    τ = 1e-3 s and at the study's τ = 0.05 s.
(b) Markers against the Eulerian density of the matched closure at the same
    time (t = 100 s from a uniform start, and the steady state after 200 s), on
    62 × 10 bins of 8 × 10 mm, versus the number of markers N (sub-runs of one
    run: each marker's noise depends only on its own index) and versus Δt,
    for ``consistent ↔ fick`` and ``paper ↔ ito`` (τ = Δt/2). The L1 distance
    is fitted by ``ε² = A/N + F²``: the sampling part falls like N^-1/2 and F is
    the floor. Because the floors are below the noise of 10⁶ markers, the
    systematic part is also measured directly by the debiased L2 distance
    ``B² = Σ (p̂ − p)² − p̂(1 − p̂)/(N − 1)``
    (:func:`popbal.lagrangian.systematic_l2`), whose noise is far smaller.
(c) The mismatched pair ``paper ↔ fick`` (τ = Δt/2): the floor that remains, next
    to the L1 distance between the Eulerian ito and fick densities it predicts.
(d) The time-step floor where the reference is exact: a closed cell whose flow
    runs along the level sets of p (:func:`popbal.verification.rotating_cell_field`), so that the fick
    steady state is ``P ∝ p^(−α)`` and, for f = 1, the ito one ``P ∝ 1/p``.

Markers use the default 248 × 50 field; the Eulerian reference of (b) and (c)
is solved on 496 × 100 cells of the same analytic field (its error on the bins
is given by (a)); the same-grid 248 × 50 Eulerian distance is tabulated too.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numba
import numpy as np
from provenance import provenance, with_provenance_line
from scipy.optimize import nnls

import popbal
from popbal.closures import KineticStressSegregation
from popbal.fields.perpetual_avalanche import SPECIFICATION_PRESSURE
from popbal.lagrangian import LagrangianIntruder, lagrangian_intruder, marker_l1, systematic_l2
from popbal.lagrangian.comparison import bin_probabilities
from popbal.statistics import l1_distance
from popbal.verification import power_law_density, rotating_cell_field, rotating_cell_pressure

RESULTS = Path(__file__).resolve().parent / "results"
#: The stored results were computed on MODEL.md §7's field with large grains towards lower K (the
#: defaults before issue 12); a convergence study of the numerics, valid for any closure.
SEGREGATION = KineticStressSegregation("lower")

SIZES = (4.9, 3.4, 2.1, 1.6, 1.2)
FOCUS = 3.4
PAPER_TAU, STUDY_TAU = 1e-3, 0.05
EULERIAN_SHAPES = ((124, 25), (248, 50), (496, 100), (992, 200))
REFERENCE_SHAPE = (496, 100)
BINS = (62, 10)
STEPS = (0.2, 0.1, 0.05)
MARKERS = {0.2: 1_000_000, 0.1: 1_000_000, 0.05: 500_000}
N_SIZES = 100_000
T_SHORT, T_LONG = 100.0, 200.0
EULER_DT = 0.05
SUBSETS = (1_000, 3_000, 10_000, 30_000, 100_000, 200_000, 1_000_000)
CELL_SHAPE, CELL_PRESSURE, CELL_BINS, CELL_MARKERS = (80, 40), 2e-2, (10, 5), 1_000_000
CELL_SIZE, CELL_TAU = 2.0, 0.05
CELL_RUNS = {"consistent": ((0.16, 0.08, 0.04), 15.0), "paper": ((0.16, 0.08, 0.04), 40.0)}


@dataclass
class Curve:
    """L1 distance against N for one marker run and one Eulerian density."""

    label: str
    dt: float
    counts: np.ndarray
    errors: np.ndarray
    amplitude: float
    floor: float
    slope: float
    bias2: float
    bias2_error: float

    @property
    def bias(self) -> float:
        """Systematic L2 distance ``√max(B², 0)``."""
        return float(np.sqrt(max(self.bias2, 0.0)))

    @property
    def resolved(self) -> bool:
        """Whether B² exceeds twice its standard error."""
        return self.bias2 > 2.0 * self.bias2_error

    @property
    def bias_upper(self) -> float:
        """Upper bound ``√(max(B², 0) + 2 σ)`` of B (about 97.5 % one-sided)."""
        return float(np.sqrt(max(self.bias2, 0.0) + 2.0 * self.bias2_error))

    def bias_text(self, scale: float = 1e3) -> str:
        """``B ± σ_B`` where resolved, else ``< bound``, in units of 1/scale."""
        if self.resolved:
            return f"{scale * self.bias:.2f} ± {scale * self.bias2_error / (2 * self.bias):.2f}"
        return f"< {scale * self.bias_upper:.2f}"


def _finish_dt_axes(ax) -> None:
    """Log–log axes of the systematic distance B against the time step."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("Δt (s)")
    ax.set_ylabel("systematic L2 distance B")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)


def fit(counts: np.ndarray, errors: np.ndarray) -> tuple[float, float, float]:
    """``√A`` and ``F`` of ``ε² = A/N + F²`` (non-negative least squares in relative error), and the log–log slope over N ≤ 1e5."""
    design = np.column_stack((1.0 / counts, np.ones_like(counts))) / errors[:, None] ** 2
    (a, f2), _ = nnls(design, np.ones_like(counts))
    small = counts <= 100_000
    slope = np.polyfit(np.log(counts[small]), np.log(errors[small]), 1)[0]
    return float(np.sqrt(max(a, 0.0))), float(np.sqrt(max(f2, 0.0))), float(slope)


def curve(
    label: str,
    run: LagrangianIntruder,
    grid: popbal.RectilinearGrid,
    density: np.ndarray,
    snapshot: int,
    bins: tuple[int, int] = BINS,
) -> Curve:
    counts = np.array([n for n in SUBSETS if n <= run.n_markers], dtype=float)
    errors = np.array([marker_l1(run, grid, density, bins, snapshot=snapshot, n_markers=int(n)) for n in counts])
    bias2, bias2_error = systematic_l2(run, grid, density, bins, snapshot=snapshot)
    return Curve(label, run.dt, counts, errors, *fit(counts, errors), bias2, bias2_error)


class Eulerian:
    """Eulerian densities (cached): at ``T_SHORT`` by backward Euler, and steady."""

    def __init__(self) -> None:
        self.fields = {shape: popbal.perpetual_avalanche(shape, **SPECIFICATION_PRESSURE) for shape in EULERIAN_SHAPES}
        self._cache: dict[tuple, np.ndarray] = {}

    def transient(self, shape: tuple[int, int], size: float, closure: str, tau: float, dt: float = EULER_DT) -> np.ndarray:
        key = ("transient", shape, size, closure, tau, dt)
        if key not in self._cache:
            run = popbal.evolve_intruder(
                self.fields[shape],
                size,
                T_SHORT,
                dt=dt,
                tau=tau,
                closure=closure,
                n_snapshots=2,
                segregation=SEGREGATION,
                scheme="exponential_fitting",
            )
            self._cache[key] = run.density
        return self._cache[key]

    def steady(self, shape: tuple[int, int], size: float, closure: str, tau: float) -> np.ndarray:
        key = ("steady", shape, size, closure, tau)
        if key not in self._cache:
            # the study measures the exponentially fitted solve on each data grid, as the transient runs use it;
            # the default adaptive solve converges independently of the data grid, so it would not be a grid study
            self._cache[key] = popbal.steady_intruder(
                self.fields[shape],
                size,
                tau=tau,
                closure=closure,
                segregation=SEGREGATION,
                resolution="field",
                scheme="exponential_fitting",
                estimate_error=False,
            ).density
        return self._cache[key]

    def bins(self, shape: tuple[int, int], density: np.ndarray, bins: tuple[int, int] = BINS) -> np.ndarray:
        return bin_probabilities(self.fields[shape].grid, density, bins)


# ------------------------------------------------------------------------------------------- (a)
def eulerian_self_convergence(eulerian: Eulerian) -> tuple[list[str], dict]:
    coarsest = EULERIAN_SHAPES[0]
    lines = [
        "## (a) Eulerian self-convergence (steady, fick)",
        "",
        f"L1 change of the steady density between successive grids, aggregated onto the {coarsest[0]} × {coarsest[1]} "
        "cells; observed order p = log₂(change ratio).",
        "",
        "| τ (s) | s/s̄ | " + " | ".join(f"{a[0]}→{b[0]}" for a, b in zip(EULERIAN_SHAPES, EULERIAN_SHAPES[1:])) + " | orders p |",
        "|---|---|" + "---|" * (len(EULERIAN_SHAPES) - 1) + "---|",
    ]
    changes = {}
    for tau in (PAPER_TAU, STUDY_TAU):
        for size in SIZES:
            masses = [eulerian.bins(s, eulerian.steady(s, size, "fick", tau), coarsest) for s in EULERIAN_SHAPES]
            change = np.array([np.abs(a - b).sum() for a, b in zip(masses, masses[1:])])
            orders = np.log2(change[:-1] / change[1:])
            changes[(tau, size)] = change
            lines.append(
                f"| {tau:g} | {size} | " + " | ".join(f"{c:.4f}" for c in change) + " | " + ", ".join(f"{p:.2f}" for p in orders) + " |"
            )
            print(f"(a) τ = {tau:g}, s/s̄ = {size}: changes {np.round(change, 4)}, orders {np.round(orders, 2)}")
    return lines, changes


def plot_self_convergence(changes: dict) -> str:
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True, sharey=True)
    spacing = np.array([0.496 / shape[0] for shape in EULERIAN_SHAPES[1:]]) * 1e3
    for ax, tau in zip(axes, (PAPER_TAU, STUDY_TAU)):
        for size in SIZES:
            ax.loglog(spacing, changes[(tau, size)], "o-", label=f"s/s̄ = {size}")
        ax.loglog(spacing, changes[(tau, SIZES[-1])][0] * (spacing / spacing[0]), "k:", label="first order")
        ax.set_xlabel("finer grid spacing h (mm)")
        ax.set_title(f"τ = {tau:g} s", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("L1 change to the next coarser grid")
    axes[1].legend(fontsize=8)
    name = "convergence_eulerian.png"
    fig.savefig(RESULTS / name, dpi=120)
    plt.close(fig)
    return name


# ------------------------------------------------------------------------------------------ (b, c)
def focus_study(eulerian: Eulerian) -> tuple[list[str], dict]:
    """All step sizes and N for the focus size; returns table lines and curves by (pair, dt)."""
    curves: dict[tuple[str, float], Curve] = {}
    rows = []
    reference = eulerian.fields[REFERENCE_SHAPE].grid
    same_grid = eulerian.fields[(248, 50)].grid
    for scheme in ("consistent", "paper"):
        for dt in STEPS:
            longest = dt == STEPS[0]
            tau = STUDY_TAU if scheme == "consistent" else dt / 2
            start = time.perf_counter()
            run = lagrangian_intruder(
                eulerian.fields[(248, 50)],
                FOCUS,
                n_markers=MARKERS[dt],
                t_end=T_LONG if longest else T_SHORT,
                dt=dt,
                noise_scheme=scheme,
                tau=tau if scheme == "consistent" else None,
                seed=17,
                snapshot_times=[T_SHORT],
                segregation=SEGREGATION,
            )
            elapsed = time.perf_counter() - start
            pairs = [(f"{scheme} ↔ {run.params.closure}", run.params.closure)]
            pairs += [("paper ↔ fick", "fick")] if scheme == "paper" else []
            for label, closure in pairs:
                result = curve(label, run, reference, eulerian.transient(REFERENCE_SHAPE, FOCUS, closure, tau), snapshot=0)
                curves[(label, dt)] = result
                same_density = eulerian.transient((248, 50), FOCUS, closure, tau)
                same = marker_l1(run, same_grid, same_density, BINS, snapshot=0)
                full = l1_distance(same_grid, run.histogram(snapshot=0), same_density)
                long_time = "–"
                if longest:
                    steady = eulerian.steady(REFERENCE_SHAPE, FOCUS, closure, tau)
                    long_time = f"{marker_l1(run, reference, steady, BINS, snapshot=-1):.4f}"
                rows.append(
                    f"| {label} | {dt:g} | {tau:g} | {run.n_markers:.0e} | {result.errors[-1]:.4f} | {result.slope:.2f} | "
                    f"{result.amplitude:.3g} | {result.floor:.4f} | {result.bias_text()} | {same:.4f} | {full:.3f} | {long_time} |"
                )
                print(
                    f"(b/c) {label}, Δt = {dt:g} s, τ = {tau:g} s, N = {run.n_markers}: L1 {result.errors[-1]:.4f}, "
                    f"slope {result.slope:.2f}, √A {result.amplitude:.3g}, floor {result.floor:.4f}, systematic L2 "
                    f"B = {result.bias_text()} e-3 (B² = {result.bias2:.2e} ± {result.bias2_error:.1e}), same-grid {same:.4f}, "
                    f"full-grid {full:.3f}, steady {long_time} ({elapsed:.0f} s, "
                    f"{run.info['marker_steps_per_second']:.3g} marker-steps/s)",
                    flush=True,
                )
    lines = [
        f"## (b, c) Markers against the Eulerian density, s/s̄ = {FOCUS}",
        "",
        f"L1 on {BINS[0]} × {BINS[1]} bins at t = {T_SHORT:g} s from a uniform start against the Eulerian "
        f"{REFERENCE_SHAPE[0]} × {REFERENCE_SHAPE[1]} density (backward Euler, Δt = {EULER_DT} s) at N markers; the "
        "slope of log L1 against log N over N ≤ 1e5; √A and floor F of the fit ε² = A/N + F² over all N; the "
        "systematic L2 distance B (×10⁻³, with its standard error); the L1 against the same-grid 248 × 50 Eulerian "
        "density on the same bins, and on the full 248 × 50 grid (12 400 bins, so mostly sampling noise); and, for "
        f"Δt = {STEPS[0]:g} s, the L1 at t = {T_LONG:g} s against the steady density. consistent uses "
        f"τ = {STUDY_TAU} s; paper has τ = Δt/2.",
        "",
        "| pair | Δt (s) | τ (s) | N | L1 at N | slope | √A | floor F | B (×10⁻³) | L1 vs 248×50 | L1 full grid | L1 steady |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
    ]
    return lines, curves


def plot_focus(curves: dict) -> tuple[str, str]:
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True, sharey=True)
    panels = {"consistent ↔ fick": axes[0], "paper ↔ ito": axes[1], "paper ↔ fick": axes[1]}
    colours = dict(zip(STEPS, ("tab:red", "tab:orange", "tab:blue")))
    for (label, dt), result in curves.items():
        ax = panels[label]
        style = "--" if label == "paper ↔ fick" else "-"
        ax.loglog(result.counts, result.errors, "o" + style, color=colours[dt], label=f"{label}, Δt = {dt:g} s")
    for ax, label in zip(axes, ("consistent ↔ fick", "paper ↔ ito")):
        first = curves[(label, STEPS[0])]
        ax.loglog(first.counts, first.errors[0] * np.sqrt(first.counts[0] / first.counts), "k:", label="N^-1/2")
        ax.set_xlabel("markers N")
        ax.set_title(label + (" (dashed: paper ↔ fick)" if label == "paper ↔ ito" else ""), fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel(f"L1 on {BINS[0]} × {BINS[1]} bins at t = {T_SHORT:g} s")
    first = "convergence_markers_N.png"
    fig.savefig(RESULTS / first, dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5.5, 4), constrained_layout=True)
    for label, marker in (("consistent ↔ fick", "o"), ("paper ↔ ito", "s"), ("paper ↔ fick", "^")):
        results = [curves[(label, dt)] for dt in STEPS]
        line = ax.plot(STEPS, [r.bias if r.resolved else r.bias_upper for r in results], marker + "-", label=label)[0]
        for dt, r in zip(STEPS, results):
            if not r.resolved:  # an upper bound: open marker with a downward arrow
                ax.plot([dt], [r.bias_upper], marker, mfc="white", color=line.get_color())
                ax.annotate("", (dt, r.bias_upper / 2), (dt, r.bias_upper), arrowprops=dict(arrowstyle="->", color=line.get_color()))
    ax.plot(STEPS, curves[("paper ↔ fick", STEPS[0])].bias_upper * np.array(STEPS) / STEPS[0], "k:", label="∝ Δt")
    _finish_dt_axes(ax)
    second = "convergence_markers_dt.png"
    fig.savefig(RESULTS / second, dpi=120)
    plt.close(fig)
    return first, second


def size_study(eulerian: Eulerian) -> list[str]:
    """Both schemes at the middle Δt and N = 1e5 for every paper size."""
    dt = STEPS[1]
    rows = []
    for size in SIZES:
        cells = []
        for scheme in ("consistent", "paper"):
            tau = STUDY_TAU if scheme == "consistent" else dt / 2
            run = lagrangian_intruder(
                eulerian.fields[(248, 50)],
                size,
                n_markers=N_SIZES,
                t_end=T_SHORT,
                dt=dt,
                noise_scheme=scheme,
                tau=tau if scheme == "consistent" else None,
                seed=29,
                segregation=SEGREGATION,
            )
            closures = (run.params.closure,) + (("fick",) if scheme == "paper" else ())
            for closure in closures:
                result = curve(
                    "", run, eulerian.fields[REFERENCE_SHAPE].grid, eulerian.transient(REFERENCE_SHAPE, size, closure, tau), snapshot=-1
                )
                cells.append(f"{result.errors[-1]:.4f} (B {result.bias_text()})")
        ito = eulerian.bins(REFERENCE_SHAPE, eulerian.transient(REFERENCE_SHAPE, size, "ito", dt / 2))
        fick = eulerian.bins(REFERENCE_SHAPE, eulerian.transient(REFERENCE_SHAPE, size, "fick", dt / 2))
        predicted = np.abs(ito - fick).sum()
        rows.append(f"| {size} | " + " | ".join(cells) + f" | {predicted:.4f} |")
        print(f"(sizes) s/s̄ = {size}: " + ", ".join(cells) + f", Eulerian ito–fick {predicted:.4f}", flush=True)
    return [
        f"## All five paper sizes (Δt = {dt} s, N = {N_SIZES:.0e}, t = {T_SHORT:g} s)",
        "",
        "L1 at N on the same bins, with the systematic L2 distance B (×10⁻³); the last column is the L1 distance "
        "between the Eulerian ito and fick densities at τ = Δt/2, the floor that the mismatched pair should show.",
        "",
        "| s/s̄ | consistent ↔ fick | paper ↔ ito | paper ↔ fick | Eulerian ito vs fick |",
        "|---|---|---|---|---|",
        *rows,
    ]


def time_error(eulerian: Eulerian) -> list[str]:
    """Backward Euler time error of the Eulerian references: Δt = 0.05 s against 0.025 s."""
    rows = []
    for closure, tau in (("fick", STUDY_TAU), ("ito", STEPS[-1] / 2), ("fick", STEPS[-1] / 2)):
        coarse = eulerian.bins(REFERENCE_SHAPE, eulerian.transient(REFERENCE_SHAPE, FOCUS, closure, tau))
        fine = eulerian.bins(REFERENCE_SHAPE, eulerian.transient(REFERENCE_SHAPE, FOCUS, closure, tau, EULER_DT / 2))
        rows.append(f"| {closure} | {tau:g} | {np.abs(coarse - fine).sum():.2e} |")
        print(f"(time) {closure}, τ = {tau:g}: L1(Δt = {EULER_DT}, {EULER_DT / 2}) = {np.abs(coarse - fine).sum():.2e}")
    return [
        "### Eulerian time error",
        "",
        f"L1 between backward Euler with Δt = {EULER_DT} s and {EULER_DT / 2} s at t = {T_SHORT:g} s "
        f"(s/s̄ = {FOCUS}, {REFERENCE_SHAPE[0]} × {REFERENCE_SHAPE[1]}, first order: the error of Δt = {EULER_DT} s "
        "is about this):",
        "",
        "| closure | τ (s) | L1 |",
        "|---|---|---|",
        *rows,
    ]


def exact_cell_density(exponent: float) -> tuple[popbal.RectilinearGrid, np.ndarray]:
    """``P ∝ p^(−exponent)`` of the rotating cell on a 400 × 200 grid of its box (analytic p at the centres)."""
    cell = rotating_cell_field(CELL_SHAPE, p0=CELL_PRESSURE)
    grid = popbal.RectilinearGrid.uniform((400, 200), cell.grid.x_edges[-1], cell.grid.z_edges[-1])
    pressure = rotating_cell_pressure(grid.x, grid.z, grid.x_edges[-1], grid.z_edges[-1], p0=CELL_PRESSURE)
    return grid, power_law_density(grid, pressure, -exponent)


def exact_floor_study() -> tuple[list[str], dict]:
    """Systematic distance B against Δt in the rotating cell, against its exact steady states."""
    field = rotating_cell_field(CELL_SHAPE, p0=CELL_PRESSURE)
    fraction = 1.0 / CELL_SIZE
    references = {
        "consistent": (CELL_SIZE, exact_cell_density((1 - fraction) / (22.0 * fraction * CELL_TAU))),
        "paper": (1.0, exact_cell_density(1.0)),
    }
    rows, floors = [], {}
    for scheme, (steps, duration) in CELL_RUNS.items():
        size, (grid, density) = references[scheme]
        for dt in steps:
            run = lagrangian_intruder(
                field,
                size,
                n_markers=CELL_MARKERS,
                t_end=duration,
                dt=dt,
                noise_scheme=scheme,
                tau=CELL_TAU if scheme == "consistent" else None,
                seed=23,
                segregation=SEGREGATION,
            )
            result = curve(scheme, run, grid, density, snapshot=-1, bins=CELL_BINS)
            floors[(scheme, dt)] = result
            rows.append(
                f"| {scheme} ↔ {run.params.closure} (exact) | {dt:g} | {run.params.tau:g} | {result.errors[-1]:.4f} | "
                f"{result.bias_text()} |"
            )
            print(f"(d) {scheme}, Δt = {dt:g} s: L1 {result.errors[-1]:.4f}, B = {result.bias_text()} e-3", flush=True)
    orders = {}
    for scheme, (steps, _) in CELL_RUNS.items():
        resolved = [(dt, floors[(scheme, dt)].bias) for dt in steps if floors[(scheme, dt)].resolved]
        if len(resolved) >= 2:
            dts, biases = np.array(resolved).T
            orders[scheme] = float(np.polyfit(np.log(dts), np.log(biases), 1)[0])
    order_text = "; ".join(f"{scheme}: {order:.2f}" for scheme, order in orders.items()) or "no two resolved points"
    lines = [
        "## (d) The time-step floor against exact steady states",
        "",
        f"Rotating cell of `popbal.verification.rotating_cell_field` on {CELL_SHAPE[0]} × {CELL_SHAPE[1]} cells (p₀ = {CELL_PRESSURE}), "
        f"{CELL_MARKERS:.0e} markers from a uniform start, {CELL_BINS[0]} × {CELL_BINS[1]} bins: consistent markers "
        f"(s/s̄ = {CELL_SIZE:g}, τ = {CELL_TAU} s, after {CELL_RUNS['consistent'][1]:g} s) against the exact fick state "
        f"P ∝ p^(−α); paper markers (s/s̄ = 1, after {CELL_RUNS['paper'][1]:g} s) against the exact ito state P ∝ 1/p, "
        "which does not depend on τ = Δt/2. Observed order of B in Δt (resolved points): " + order_text + ".",
        "",
        "| pair | Δt (s) | τ (s) | L1 at N | B (×10⁻³) |",
        "|---|---|---|---|---|",
        *rows,
    ]
    return lines, {"floors": floors, "orders": orders}


def plot_exact_floors(exact: dict) -> str:
    fig, ax = plt.subplots(figsize=(5.5, 4), constrained_layout=True)
    for scheme, (steps, _) in CELL_RUNS.items():
        results = [exact["floors"][(scheme, dt)] for dt in steps]
        ax.plot(steps, [r.bias if r.resolved else r.bias_upper for r in results], "o-", label=f"{scheme} (exact)")
    steps = np.array(CELL_RUNS["paper"][0])
    ax.plot(steps, exact["floors"][("paper", steps[0])].bias_upper * steps / steps[0], "k:", label="∝ Δt")
    _finish_dt_axes(ax)
    name = "convergence_exact_dt.png"
    fig.savefig(RESULTS / name, dpi=120)
    plt.close(fig)
    return name


def findings(eulerian: Eulerian, changes: dict, curves: dict, exact: dict) -> list[str]:
    """Summary sentences whose numbers are taken from the computed results."""
    finest = {tau: max(changes[(tau, size)][-1] for size in SIZES) for tau in (PAPER_TAU, STUDY_TAU)}
    orders = [np.log2(changes[(STUDY_TAU, size)][-2] / changes[(STUDY_TAU, size)][-1]) for size in SIZES]
    slopes = [c.slope for c in curves.values() if not c.label.startswith("paper ↔ fick")]

    def listing(label: str, attribute: str, scale: float = 1.0, digits: int = 4) -> str:
        return ", ".join(f"{scale * getattr(curves[(label, dt)], attribute):.{digits}f}" for dt in STEPS)

    def biases(label: str) -> str:
        return ", ".join(curves[(label, dt)].bias_text() for dt in STEPS)

    predicted = [
        np.abs(
            eulerian.bins(REFERENCE_SHAPE, eulerian.transient(REFERENCE_SHAPE, FOCUS, "ito", dt / 2))
            - eulerian.bins(REFERENCE_SHAPE, eulerian.transient(REFERENCE_SHAPE, FOCUS, "fick", dt / 2))
        ).sum()
        for dt in STEPS
    ]
    reference_l2 = np.sqrt(
        np.sum(
            (
                eulerian.bins(REFERENCE_SHAPE, eulerian.steady(REFERENCE_SHAPE, FOCUS, "fick", STUDY_TAU))
                - eulerian.bins((992, 200), eulerian.steady((992, 200), FOCUS, "fick", STUDY_TAU))
            )
            ** 2
        )
    )
    steps = ", ".join(f"{dt:g}" for dt in STEPS)
    return [
        "## Findings",
        "",
        f"- At the paper's τ = {PAPER_TAU:g} s the Eulerian steady density is far from grid-converged: the L1 change "
        f"between the two finest grids reaches {finest[PAPER_TAU]:.3f} (cell Péclet numbers of order 10², where the "
        "exponentially fitted fluxes add crosswind numerical diffusion). A marker–Eulerian comparison at that τ would "
        f"measure the Eulerian error, so (b) and (c) use τ = {STUDY_TAU} s, where the largest change between the two "
        f"finest grids is {finest[STUDY_TAU]:.4f} and the observed orders on the finest pair are "
        f"{min(orders):.2f}–{max(orders):.2f}.",
        f"- Matched pairs, L1 against N: log–log slopes over N ≤ 1e5 are {min(slopes):.2f} … {max(slopes):.2f} (N^-1/2 is −0.5).",
        f"- Floors for Δt = {steps} s. Fitted L1 floors F: consistent ↔ fick {listing('consistent ↔ fick', 'floor')}; "
        f"paper ↔ ito {listing('paper ↔ ito', 'floor')}. Systematic L2 distances B (×10⁻³): consistent ↔ fick "
        f"{biases('consistent ↔ fick')}; paper ↔ ito {biases('paper ↔ ito')}; the "
        f"Eulerian reference itself differs from the 992 × 200 solution by B = {1e3 * reference_l2:.2f} × 10⁻³ "
        "(fick, steady).",
        f"- Mismatched pair paper ↔ fick: L1 floors F {listing('paper ↔ fick', 'floor')} and B (×10⁻³) "
        f"{biases('paper ↔ fick')} for the same Δt, against an Eulerian ito–fick L1 distance of "
        f"{', '.join(f'{p:.4f}' for p in predicted)} at τ = Δt/2: the spurious drift −∇D of naive kicks, which no "
        "number of markers removes.",
        "- Against exact steady states (d), B for Δt = "
        + "; ".join(
            f"{scheme} {', '.join(f'{dt:g}' for dt in steps)} s: " + ", ".join(exact["floors"][(scheme, dt)].bias_text() for dt in steps)
            for scheme, (steps, _) in CELL_RUNS.items()
        )
        + " (×10⁻³); observed orders in Δt: "
        + ("; ".join(f"{scheme} {order:.2f}" for scheme, order in exact["orders"].items()) or "not resolved")
        + ".",
    ]


def main() -> None:
    start = time.perf_counter()
    RESULTS.mkdir(parents=True, exist_ok=True)
    eulerian = Eulerian()
    part_a, changes = eulerian_self_convergence(eulerian)
    eulerian_plot = plot_self_convergence(changes)
    part_b, curves = focus_study(eulerian)
    n_plot, dt_plot = plot_focus(curves)
    part_sizes = size_study(eulerian)
    part_time = time_error(eulerian)
    part_exact, exact = exact_floor_study()
    exact_plot = plot_exact_floors(exact)
    summary = findings(eulerian, changes, curves, exact)
    elapsed = time.perf_counter() - start
    text = [
        "# Euler–Lagrange convergence study",
        "",
        f"Written by `validation/convergence.py` in {elapsed / 60:.1f} min on {numba.get_num_threads()} "
        "threads. Every number below is computed by that script.",
        "",
        *summary,
        "",
        *part_a,
        "",
        f"![Eulerian self-convergence]({eulerian_plot})",
        "",
        *part_b,
        "",
        f"![L1 against N]({n_plot})",
        "",
        f"![floor against Δt]({dt_plot})",
        "",
        *part_sizes,
        "",
        *part_time,
        "",
        *part_exact,
        "",
        f"![floor against Δt, exact references]({exact_plot})",
        "",
    ]
    (RESULTS / "convergence.md").write_text(with_provenance_line("\n".join(text), provenance(__file__)), encoding="utf-8")
    print(f"wrote {RESULTS / 'convergence.md'} in {elapsed:.0f} s")


if __name__ == "__main__":
    main()
