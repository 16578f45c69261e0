"""Euler against Lagrange at the paper's τ = 1 ms, five sizes, two models (issue 11, item 5).

    python validation/markers_paper_tau.py      # ~10 min on 2 cores

For each model — popbal's default (kinetic stress towards higher K on today's
analytic field) and MODEL.md §7's (towards lower K on its field, the defaults
before issue 12) — and each of the paper's five sizes: 20 000 fick-consistent
markers (Euler–Maruyama with the Itô drift, Δt = 0.01 s) from a uniform start,
20 snapshots 5 s apart over 205–300 s of flow, against the Eulerian transient
from the same start at the same times (``evolve_intruder``, corrected scheme,
Δt = 0.05 s; the like-for-like comparison), and against the converged steady
map (which the slowest modes, decaying over ~60 s, have not quite reached). The markers' own errors: sampling (the spread of the
snapshot means, which are correlated over the ~60 s relaxation, so it is a lower
bound; the standard error of 20 000 independent markers is std/√20000 ≈ 0.7 %
of the width) and time stepping, bounded by a run at Δt = 0.02 s for s/s̄ = 4.9
(Euler–Maruyama is first order in Δt: the Δt = 0.01 s bias is about the
difference between the two). Writes ``validation/results/markers_paper_tau.md``.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
from provenance import provenance, with_provenance_line

import popbal
from popbal.closures import KineticStressSegregation
from popbal.fields.perpetual_avalanche import SPECIFICATION_PRESSURE
from popbal.io.atomic import write_text_atomic
from popbal.numerics.accuracy import density_moments

OUT = Path(__file__).resolve().parent / "results" / "markers_paper_tau.md"
SIZES = (4.9, 3.4, 2.1, 1.6, 1.2)
MARKERS, T_END, DT = 20_000, 300.0, 0.01
SNAPSHOTS = [float(t) for t in np.arange(205.0, 301.0, 5.0)]
MODELS = {
    "default": (popbal.default_field, KineticStressSegregation("higher")),
    "MODEL.md §7, towards lower": (
        lambda: popbal.perpetual_avalanche((248, 50), **SPECIFICATION_PRESSURE),
        KineticStressSegregation("lower"),
    ),
}


def marker_moments(field, size: float, segregation, dt: float, seed: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Mean over the snapshots of (centroid x, z, std x, z), their spread, and the wall time."""
    start = time.perf_counter()
    run = popbal.lagrangian_intruder(
        field,
        size,
        n_markers=MARKERS,
        t_end=T_END,
        dt=dt,
        noise_scheme="consistent",
        seed=seed,
        tau=1e-3,
        snapshot_times=SNAPSHOTS,
        segregation=segregation,
    )
    batches = np.array([[s[:, 0].mean(), s[:, 1].mean(), s[:, 0].std(), s[:, 1].std()] for s in run.snapshots])
    return batches.mean(axis=0), batches.std(axis=0, ddof=1), time.perf_counter() - start


def transient_moments(field, size: float, segregation) -> np.ndarray:
    """Mean over the snapshot times of the Eulerian transient's (centroid x, z, std x, z), m."""
    run = popbal.evolve_intruder(field, size, T_END, dt=0.05, segregation=segregation, n_snapshots=int(T_END / 5) + 1)
    keep = np.isin(np.round(run.times, 6), np.round(SNAPSHOTS, 6))
    assert keep.sum() == len(SNAPSHOTS), "the transient's snapshots must fall on the markers' times"
    return np.mean([density_moments(field.grid, d).as_array() for d in run.densities[keep]], axis=0)


def main() -> None:
    lines = [
        "# Converged Eulerian densities against fick-consistent markers at c = 22 1/s, τ = 1 ms",
        "",
        f"`python validation/markers_paper_tau.py`; load average {os.getloadavg()[0]:.2f} on 2 cores. "
        f"{MARKERS} markers, Δt = {DT} s, snapshots from 205 to 300 s. Lengths in mm; "
        "markers ± the spread of the snapshot means.",
        "",
        "| model | s/s̄ | markers centroid x, z | Euler transient centroid x, z | markers std x, z | "
        "Euler transient std x, z | markers − transient (x, z) | steady std x, z (est. error) | marker wall (s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    dt_rows = []
    for name, (make_field, segregation) in MODELS.items():
        field = make_field()
        for k, size in enumerate(SIZES):
            steady = popbal.steady_intruder(field, size, segregation=segregation)
            s = steady.moments().as_array() * 1e3
            e = transient_moments(field, size, segregation) * 1e3
            mean, spread, wall = marker_moments(field, size, segregation, DT, seed=31 + k)
            mean, spread = mean * 1e3, spread * 1e3
            gap = (mean[2:] - e[2:]) / e[2:]
            lines.append(
                f"| {name} | {size} | {mean[0]:.1f} ± {spread[0]:.1f}, {mean[1]:.2f} ± {spread[1]:.2f} | {e[0]:.1f}, {e[1]:.2f} | "
                f"{mean[2]:.2f} ± {spread[2]:.2f}, {mean[3]:.3f} ± {spread[3]:.3f} | {e[2]:.2f}, {e[3]:.3f} | "
                f"{100 * gap[0]:+.1f} %, {100 * gap[1]:+.1f} % | {s[2]:.2f}, {s[3]:.3f} "
                f"({100 * steady.error_estimate.relative_width:.2f} %) | {wall:.0f} |"
            )
            print(lines[-1], flush=True)
            if size == 4.9:
                coarse, _, _ = marker_moments(field, size, segregation, 2 * DT, seed=31 + k)
                bias = (mean[2:] - coarse[2:] * 1e3) / s[2:]
                dt_rows.append(
                    f"| {name} | {size} | {coarse[2] * 1e3:.2f}, {coarse[3] * 1e3:.3f} | {mean[2]:.2f}, {mean[3]:.3f} | "
                    f"{100 * bias[0]:+.1f} %, {100 * bias[1]:+.1f} % |"
                )
                print(dt_rows[-1], flush=True)
    lines += [
        "",
        "Time-step bias of the markers (first order: the Δt = 0.01 s bias ≈ the change from Δt = 0.02 s):",
        "",
        "| model | s/s̄ | markers std x, z at Δt = 0.02 s | at 0.01 s | change, of the Euler width |",
        "|---|---|---|---|---|",
        *dt_rows,
    ]
    text = "\n".join(lines) + "\n"
    write_text_atomic(OUT, with_provenance_line(text, provenance(__file__)))
    print(text)


if __name__ == "__main__":
    main()
