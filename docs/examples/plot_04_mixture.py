"""
A polydisperse mixture: mean size and d10/d50/d90 maps
======================================================

A log-normal size distribution (median 1, σ = 0.3 in ln s) cut into 8 classes of equal volume,
solved for its steady state on a 124 × 25 version of the analytic field, whose grid the solve refines
until every class map's estimated error is within 2 %. Each class obeys its own
transport equation, coupled through the local harmonic-mean size, and the classes' volume
fractions add up to one in every cell. The local size distribution gives the d10, d50 and d90
maps a sieve analysis of a core sample would measure.
"""

import matplotlib.pyplot as plt

import popbal

field = popbal.perpetual_avalanche((124, 25))
classes = popbal.size_classes(lognormal=(1.0, 0.3), n=8)
# the corrected scheme's Picard iteration is stopped at an estimated 1e-3 in L1 per class (default
# 1e-4) and the class-count part of the estimate is skipped, to keep the example to a few seconds;
# the grid estimate decides the refinement, so it is always made
mix = popbal.steady_mixture(field, sizes=classes.sizes, fractions=classes.fractions, estimate_error=False, picard_tolerance=1e-3)
grid = mix.field.grid  # the refined grid the answer is on

maps = {
    "mean size": mix.mean_size,
    "d10": mix.size_quantile(0.1),
    "d50": mix.size_quantile(0.5),
    "d90": mix.size_quantile(0.9),
}
fig, axes = plt.subplots(len(maps), 1, figsize=(7.5, 6.5), sharex=True, layout="constrained")
for ax, (name, values) in zip(axes, maps.items()):
    mesh = ax.pcolormesh(1e3 * grid.x_edges, 1e3 * grid.z_edges, values.T, cmap="viridis")
    ax.set_aspect("equal")
    ax.set_ylabel("z (mm)")
    ax.set_title(name + " (in units of s̄)", loc="left", fontsize=9)
    fig.colorbar(mesh, ax=ax, shrink=0.9)
axes[-1].set_xlabel("x (mm)")
plt.show()

# %%
# Volume is conserved class by class and the fractions sum to one to round-off.
print("classes:", [round(float(s), 3) for s in classes.sizes])
print("grids solved:", [(level["level"], level["shape"]) for level in mix.info["levels"]])
print("largest estimated relative width error:", max(e.relative_width for e in mix.error_estimate))
print("Newton iterations:", mix.iterations, " residual:", mix.residual)
print("max |Σ_k φ_k − 1| =", float(abs(mix.phi.sum(axis=-1) - 1).max()))
local = mix.distribution_at(0.35, 0.045)
print(f"at (350, 45) mm: d50 = {local.quantile(0.5):.3f}, mean size {local.mean_size:.3f}")
