"""Steady mixtures on the default field: maps of the mean size and of each class.

Run: ``python validation/mixture_maps.py`` (about half a minute on 2 cores); writes
``validation/results/mixture_bidisperse_{mean_size,d10_d50_d90,classes}.png`` (a 50:50
mixture of sizes 1 and 2) and ``mixture_lognormal_{mean_size,d10_d50_d90,classes}.png``
(a log-normal distribution, median 1, σ = 0.3 of ln s, cut into 8 classes), with the
default model and scheme (corrected, with its error estimate), and prints the solver
diagnostics of both.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # threaded BLAS on short vectors only adds contention

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import popbal  # noqa: E402
from popbal.mixture import size_classes, steady_mixture  # noqa: E402
from popbal.mixture.maps import plot_class_fractions, plot_mean_sizes, plot_size_quantiles  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
CASES = {
    "bidisperse": (size_classes([1.0, 2.0], [0.5, 0.5]), "50:50, sizes 1 and 2"),
    "lognormal": (size_classes(lognormal=(1.0, 0.3), n=8), "log-normal, 8 classes"),
}


def main() -> None:
    field = popbal.default_field()
    for name, (classes, title) in CASES.items():
        state = steady_mixture(field, classes, resolution="field")
        mean = state.mean_size
        depth_profile = np.nanmean(mean, axis=0)
        print(
            f"{name}: {len(classes)} classes, {state.iterations} Newton steps, residual {state.residual:.1e}, "
            f"{state.info['wall_time']:.1f} s; max inventory error {state.inventory_error.max():.1e}, "
            f"max |Σφ − 1| {state.sum_error:.1e}, min φ {state.min_fraction:.1e}; mean size {np.nanmin(mean):.3f} … "
            f"{np.nanmax(mean):.3f}, largest (x-averaged) at z = {field.z[np.argmax(depth_profile)]:.3f} m; "
            f"{state.info['scheme']} scheme, {state.info.get('picard_steps', 0)} Picard steps, largest estimated class L1 error "
            f"{max(e.l1 for e in state.error_estimate):.1e}"
        )
        title = f"{title} ({state.info['scheme']}, est. L1 error ≤ {max(e.l1 for e in state.error_estimate):.2g})"
        for path in (
            plot_mean_sizes(RESULTS / f"mixture_{name}_mean_size.png", state, title),
            plot_size_quantiles(RESULTS / f"mixture_{name}_d10_d50_d90.png", state, title),
            plot_class_fractions(RESULTS / f"mixture_{name}_classes.png", state, title),
        ):
            print(f"  wrote {path}")


if __name__ == "__main__":
    main()
