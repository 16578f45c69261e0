"""How hard the top wall of a walled campaign cell strikes the loose bed at the start of a run.

Replays the first ``--steps`` time steps of a run's own deck (``shear.in`` and ``shear.data`` of a run
directory under ``validation/dem/runs/campaign``; read-only there, nothing is written) in LAMMPS, with
lost atoms reported instead of fatal, and prints every ``--every`` steps the lid's height and vertical
velocity and the lowest grain's centre height above the bottom wall's centre line. The lid starts above
the loose initial lattice and falls under its load (``fix aveforce``) with nothing to slow it, so it
strikes the bed at several m/s; a grain pressed below the wall disks' radius (3.3 mm for s̄ = 6.6 mm)
is being pushed into the wall row, and one pushed through it leaves the box (LAMMPS "Lost atoms",
which ended e_seed2 at 0.12–0.16 s). The replay is not the run's segmentation into sample intervals,
so it need not lose the same grain at the same step. It needs the deck a run wrote at its start: a run
continued from a checkpoint has a deck that reads its restart file instead.

``--landing-speed V`` replays the same deck with the settling drag a new run gets from
``run_shear(lid_landing_speed=V)`` (:func:`popbal.dem.shear.lid_settle`), removed at the same step.

Run: ``python validation/dem/lid_impact.py e_seed2`` (seconds), ``python validation/dem/lid_impact.py e_seed3
--landing-speed 0.5 --steps 60000 --every 2000`` (about a minute).
"""

from __future__ import annotations

import argparse
import contextlib
import time
from pathlib import Path

import numpy as np
from campaign import campaign_cell

from popbal.dem.run import load_lammps
from popbal.dem.shear import lid_settle

RUNS = Path(__file__).resolve().parent / "runs" / "campaign"
#: Deck commands that write files or advance time: left out of the replay.
SKIPPED = ("run", "dump", "restart", "write_")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="a walled campaign run, e.g. e_seed2")
    parser.add_argument("--steps", type=int, default=4000, help="time steps to replay")
    parser.add_argument("--every", type=int, default=100, help="steps between reports")
    parser.add_argument("--landing-speed", type=float, default=None, help="replay with the settling drag of this speed, m/s")
    args = parser.parse_args(argv)
    directory = RUNS / args.run
    deck = (directory / "shear.in").read_text(encoding="utf-8").splitlines()
    start = time.perf_counter()
    load_lammps()
    from lammps import lammps

    lmp = lammps(cmdargs=["-log", "none", "-screen", "none"])
    with contextlib.chdir(directory):  # the deck reads its data file by a relative name
        for line in deck:
            if line.strip() and not line.strip().startswith(SKIPPED):
                lmp.command(line)
    lmp.command("thermo_modify lost warn")
    settle_steps = None
    if args.landing_speed is not None:
        geometry, seed = args.run.split("_seed")
        cell = campaign_cell(geometry, int(seed))
        commands, duration = lid_settle(cell, args.landing_speed)
        for line in commands:
            lmp.command(line)
        settle_steps = int(np.ceil(duration / cell.timestep))
        print(f"settling drag {commands[0].split()[-1]} N s/m per disk, removed after {duration:.2f} s ({settle_steps} steps)")
    lmp.command("variable lid_y equal xcm(wall_top,y)")
    lmp.command("variable lid_v equal vcm(wall_top,y)")
    total = lmp.get_natoms()
    dt = lmp.extract_global("dt")
    fastest, lowest = 0.0, np.inf
    for done in range(args.every, args.steps + 1, args.every):
        lmp.command(f"run {args.every} post no")
        if settle_steps is not None and done >= settle_steps:
            lmp.command("unfix lid_settle")
            settle_steps = None
        kind = lmp.numpy.extract_atom("type")
        y = lmp.numpy.extract_atom("x")[:, 1]
        grains = kind >= 2
        speed = lmp.extract_variable("lid_v")
        fastest, lowest = max(fastest, -speed), min(lowest, float(y[grains].min()))
        print(
            f"step {done}, t = {done * dt:.4f} s: atoms {lmp.get_natoms()} of {total}, lid at {lmp.extract_variable('lid_y') * 1e3:.1f} mm "
            f"moving {speed:+.2f} m/s, lowest grain centre {y[grains].min() * 1e3:.2f} mm",
            flush=True,
        )
    print(
        f"{args.run}: the lid fell at up to {fastest:.2f} m/s; the lowest grain centre came to {lowest * 1e3:.2f} mm above the wall's "
        f"centre line; atoms {lmp.get_natoms()} of {total} after {args.steps} steps ({time.perf_counter() - start:.0f} s)"
    )
    lmp.close()


if __name__ == "__main__":
    main()
