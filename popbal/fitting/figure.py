"""Figure of a drag-rate fit: misfit against c, per size and in total."""

from __future__ import annotations

import os
from pathlib import Path

from popbal.fitting.fit import DragRateFit
from popbal.plotting import new_figure, save_figure

#: Axis labels of the misfits.
DISTANCE_LABELS = {"kl": "KL divergence", "l1": "L1 distance", "hellinger": "Hellinger distance"}


def plot_misfit_curve(path: str | os.PathLike, fit: DragRateFit) -> Path:
    """Misfit on the scan grid of c (log axes), the optimum and its bootstrap interval.

    Parameters
    ----------
    path : path-like
        PNG file, written atomically.
    fit : DragRateFit
        With ``fit_tau`` the curve is the misfit minimised over the τ grid.
    """
    c_grid, total = fit.misfit_curve
    fig = new_figure((6.4, 4.2))
    ax = fig.subplots()
    for ratio, curve in zip(fit.size_ratios, fit.per_size_curve.T):
        ax.plot(c_grid, curve, lw=0.9, alpha=0.8, label=f"s/s̄ = {ratio:g}")
    ax.plot(c_grid, total, "k.-", lw=1.8, label="sum over sizes")
    ax.axvline(fit.c, color="crimson", lw=1.2, label=f"c = {fit.c:.3g} 1/s")
    if fit.interval is not None:
        ax.axvspan(*fit.interval, color="crimson", alpha=0.15, label=f"{100 * fit.confidence:g} % bootstrap interval")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("drag rate c (1/s)")
    ax.set_ylabel(DISTANCE_LABELS[fit.distance])
    tau_note = "best τ on the scan grid" if fit.tau_grid.size > 1 else "τ fixed"
    ax.set_title(f"misfit against c ({tau_note}; fit: τ = {fit.tau:.3g} s)", fontsize=10)
    ax.legend(fontsize=8)
    return save_figure(fig, path)
