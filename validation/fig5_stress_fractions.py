"""The paper's fig. 5 (appendix C): partial kinetic-stress fractions of bidisperse mixtures.

Run: ``python validation/fig5_stress_fractions.py``; writes
``validation/results/fig5_stress_fractions.png``.

For a small phase a and a large phase b (``s_b/s_a`` = 1.5, 3, 10, 100, 1000) with
volume fractions Φ_a and Φ_b = 1 − Φ_a, the share of the kinetic stress carried
by each phase is ``Φ_v f(s_v)`` with ``f = s̄_H/s`` (popbal's default scaling),
plotted against that phase's own volume fraction: blue for the small phase,
red for the large one. The shares add up to one (``∫ φ f ds = 1``); the small
phase carries more than its volume fraction, the large one less, and the
asymmetry grows with the size ratio.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from popbal.closures import HarmonicScaling
from popbal.io.atomic import write_atomic
from popbal.mixture import harmonic_mean_size

RESULTS = Path(__file__).resolve().parent / "results"
SIZE_RATIOS = (1.5, 3.0, 10.0, 100.0, 1000.0)


def stress_fractions(ratio: float, small_fraction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(Φ_a f(s_a), Φ_b f(s_b))`` for sizes ``(1, ratio)`` and small-phase fractions Φ_a."""
    sizes = np.array([1.0, ratio])
    phi = np.column_stack((small_fraction, 1.0 - small_fraction))
    mean = harmonic_mean_size(phi, sizes)
    scaling = HarmonicScaling()
    return phi[:, 0] * scaling(sizes[0], mean), phi[:, 1] * scaling(sizes[1], mean)


def main() -> None:
    fraction = np.linspace(0.0, 1.0, 401)
    fig, ax = plt.subplots(figsize=(7.0, 4.5), constrained_layout=True)
    shades = np.linspace(0.35, 1.0, len(SIZE_RATIOS))
    for ratio, shade in zip(SIZE_RATIOS, shades):
        small, large = stress_fractions(ratio, fraction)
        if np.max(np.abs(small + large - 1.0)) > 1e-14:
            raise RuntimeError(f"the stress fractions of ratio {ratio} do not add up to one")
        ax.plot(fraction, small, color=plt.cm.Blues(shade), label=f"small, $s_b/s_a$ = {ratio:g}")
        ax.plot(1.0 - fraction, large, color=plt.cm.Reds(shade), label=f"large, $s_b/s_a$ = {ratio:g}")
        index = fraction.size // 2
        print(f"s_b/s_a = {ratio:<6g} at Φ = 0.5: Φ_a f_a = {small[index]:.4f}, Φ_b f_b = {large[index]:.4f}")
    ax.plot([0, 1], [0, 1], color="0.6", linestyle=":", linewidth=1, label="f = 1")
    ax.set_xlabel("volume fraction $\\Phi_v$ of the phase")
    ax.set_ylabel("partial kinetic-stress fraction $\\Phi_v f(s_v)$")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_aspect("equal")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    ax.set_title("Fig. 5: kinetic-stress fractions, $f = \\bar s_H / s$", fontsize=9)
    path = write_atomic(RESULTS / "fig5_stress_fractions.png", lambda tmp: fig.savefig(tmp, dpi=150, format="png"))
    plt.close(fig)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
