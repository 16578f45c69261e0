"""Does the disk-belt cell's bulk crystallise? Bond-orientational order ψ6 of its grains.

The disk belt's bulk is nearly monodisperse (diameters ±5 %), and same-size disks on a flat belt can
template hexagonal layers in 2D; a crystallised bed would make its kinetic stress and its intruders'
paths those of sliding layers, not of a granular flow. This script re-runs the cell of the stored
field (``DEMCell(seed=1)``, as ``run_cell.py field``: 20 s of spin-up) and then samples, every
``--interval`` seconds for ``--duration`` seconds, the bulk's mean local order ⟨|ψ6,i|⟩ and its global
order |⟨ψ6,i⟩| (neighbours within 1.2 × the mean of the two diameters,
``popbal.dem.shear_sampling.psi6``; periodic along the belt), over the whole bed and in its lower
and upper halves. References, computed here by the same function: a perfect hexagonal lattice
(1, 1) and a random gas. The gravity-free shear cell of the campaign, with ±20 % diameters, reads
⟨|ψ6,i|⟩ ≈ 0.49 (``validation/dem/campaign.md``).

Writes ``validation/results/dem_belt_order.md``. Run: ``python validation/dem/belt_order.py``
(about 10–20 minutes on one core).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # validation/: the shared provenance record
from provenance import provenance, with_provenance_line  # noqa: E402

from popbal.dem import DEMCell  # noqa: E402
from popbal.dem.run import advance, atoms, lammps_session, run_spin_up  # noqa: E402
from popbal.dem.script import BULK, INPUT_NAME, write_input  # noqa: E402
from popbal.dem.shear_sampling import psi6  # noqa: E402
from popbal.io.atomic import write_text_atomic  # noqa: E402

RESULTS = Path(__file__).resolve().parents[1] / "results"


def references(rng: np.random.Generator) -> dict[str, tuple[float, float]]:
    """ψ6 of a hexagonal lattice and of a random gas of unit disks (same neighbour rule)."""
    n = 20
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    lattice = np.stack([i + 0.5 * (j % 2), j * math.sqrt(3) / 2], axis=-1).reshape(-1, 2)
    gas = rng.uniform(0, 30, (1000, 2))
    return {
        "hexagonal lattice": psi6(lattice, np.ones(n * n), (float(n), n * math.sqrt(3) / 2)),
        "random gas (~5 neighbours)": psi6(gas, np.ones(1000), (30.0, None)),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spin-up", type=float, default=20.0, help="flow time before sampling, s")
    parser.add_argument("--duration", type=float, default=10.0, help="flow time sampled, s")
    parser.add_argument("--interval", type=float, default=0.5, help="time between samples, s")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    cell = DEMCell(seed=1)
    steps_per_sample = max(round(args.interval / cell.timestep), 1)
    n_samples = max(round(args.duration / (steps_per_sample * cell.timestep)), 1)
    rows = []
    session = lammps_session(
        lambda workdir: write_input(cell, workdir), INPUT_NAME, None, "popbal-order-", args.spin_up + args.duration, "order", True
    )
    with session as (lmp, n_atoms, bar):
        done = spin = round(args.spin_up / cell.timestep)
        run_spin_up(lmp, spin, n_atoms, cell.timestep, bar)
        for _ in range(n_samples):
            done = advance(lmp, steps_per_sample, done, n_atoms, cell.timestep, bar)
            kinds, radius, x = atoms(lmp, ("type", "radius", "x"))
            bulk = kinds == BULK
            xz, diameter = x[bulk, :2], 2 * radius[bulk]
            middle = np.median(xz[:, 1])
            whole = psi6(xz, diameter, (cell.length, None))
            lower = psi6(xz[xz[:, 1] < middle], diameter[xz[:, 1] < middle], (cell.length, None))
            upper = psi6(xz[xz[:, 1] >= middle], diameter[xz[:, 1] >= middle], (cell.length, None))
            rows.append((done * cell.timestep, *whole, lower[0], upper[0]))
    table = np.array(rows)
    refs = references(np.random.default_rng(0))
    elapsed = time.perf_counter() - start
    lines = [
        "# Is the disk-belt cell's bulk crystalline? Bond-orientational order ψ6",
        "",
        f"Written by `python validation/dem/belt_order.py` in {elapsed:.0f} s: the stored field's cell "
        f"(`DEMCell(seed=1)`, {cell.n_grains} grains, diameters ±{cell.polydispersity:.0%}), {args.spin_up:g} s of spin-up, "
        f"then {n_samples} samples {steps_per_sample * cell.timestep:.2f} s apart. Method in the script's docstring.",
        "",
        "| | ⟨\\|ψ6,i\\|⟩ (local) | \\|⟨ψ6,i⟩\\| (global) |",
        "|---|---|---|",
        f"| disk-belt bulk, mean over samples | {table[:, 1].mean():.3f} (range {table[:, 1].min():.3f}–{table[:, 1].max():.3f}) "
        f"| {table[:, 2].mean():.3f} (range {table[:, 2].min():.3f}–{table[:, 2].max():.3f}) |",
        f"| its lower half (by height) | {table[:, 3].mean():.3f} | |",
        f"| its upper half | {table[:, 4].mean():.3f} | |",
        *[f"| {name} | {local:.3f} | {overall:.3f} |" for name, (local, overall) in refs.items()],
        "",
        "Reading: a crystallised bed has local order near 1, and a global order near 1 as well where one crystal spans the bed; "
        "a local order well below 1 with a small global order is a disordered, flowing packing (locally "
        "hexagonal patches that do not line up).",
    ]
    write_text_atomic(RESULTS / "dem_belt_order.md", with_provenance_line("\n".join(lines) + "\n", provenance(__file__)))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
