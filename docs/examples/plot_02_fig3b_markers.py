"""
Fig. 3b: 100 s of flow from a uniform start, popbal against 20 000 markers
==========================================================================

The paper's own computation tracked random-walking markers. Here the same question, where is a
s/s̄ = 3.4 intruder after 100 s of flow from a uniform start, is answered twice on a 124 × 25
version of the analytic field: by popbal's implicit transient (backward Euler, the corrected
scheme) and by 20 000 fick-consistent markers (RK4 advection, Euler–Maruyama noise with the
∇D drift, Δt = 0.04 s: halving it changes the markers' widths by less than 0.3 %).
The two densities agree up to the markers' sampling noise.
"""

import matplotlib.pyplot as plt
import numpy as np

import popbal

field = popbal.perpetual_avalanche((124, 25))
run = popbal.evolve_intruder(field, 3.4, t_end=100.0, dt=0.1, estimate_error=False, n_snapshots=2)
markers = popbal.lagrangian_intruder(field, 3.4, n_markers=20_000, t_end=100.0, dt=0.04, noise_scheme="consistent", seed=1)

eulerian = run.density  # the last snapshot, t = 100 s
lagrangian = markers.histogram(field.grid.x_edges, field.grid.z_edges)
vmax = max(eulerian.max(), lagrangian.max())

x_mm, z_mm = 1e3 * field.grid.x_edges, 1e3 * field.grid.z_edges
fig, axes = plt.subplots(2, 1, figsize=(7.5, 4.2), sharex=True, layout="constrained")
for ax, density, title in zip(axes, [eulerian, lagrangian], ["popbal transient", "20 000 markers"]):
    mesh = ax.pcolormesh(x_mm, z_mm, density.T, cmap="magma", vmin=0, vmax=vmax)
    ax.set_aspect("equal")
    ax.set_title(f"{title}, t = 100 s", loc="left", fontsize=9)
    ax.set_ylabel("z (mm)")
fig.colorbar(mesh, ax=axes, label="P (1/m²)", shrink=0.8)
axes[-1].set_xlabel("x (mm)")
plt.show()

# %%
# The L1 distance between the two maps, and the mass error of the transient (round-off).
area = np.outer(np.diff(field.grid.x_edges), np.diff(field.grid.z_edges))
print("L1(popbal, markers) =", round(float(np.sum(np.abs(eulerian - lagrangian) * area)), 3))
print("mass error of the transient:", run.mass_error)
