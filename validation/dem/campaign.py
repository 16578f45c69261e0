"""The DEM campaign in which the segregation drivers are not collinear: run or continue one shear-cell run.

Examples (the runs of ``validation/dem/campaign.md``)::

    python validation/dem/campaign.py a --seed 1 --duration 600
    python validation/dem/campaign.py b --seed 1 --duration 600 --intruders 1.5,2,3,4
    python validation/dem/campaign.py c --seed 1 --duration 310
    python validation/dem/campaign.py d --seed 1 --duration 310
    python validation/dem/campaign.py e --seed 1 --duration 240
    python validation/dem/campaign.py f --seed 1 --duration 310
    python validation/dem/campaign.py g --seed 1 --duration 250
    python validation/dem/campaign.py h --seed 1 --duration 250

GEOMETRY is ``a`` (``"gravity-free shear"``: periodic Kolmogorov flow), ``b``
(``"gravity uniform shear"``: Couette between rough walls under gravity and a
confining pressure) or ``c`` (``"gravity controlled shear"``: b's walls, gravity and
load plus a body force towards the linear profile between the walls' velocities, so
the shear rate is uniform while the pressure and K vary with depth), ``d`` (``"tilted
chute"``: b's rough bottom wall at rest, no top wall, a free surface ≈ 30 s̄ deep, gravity
tilted by 21°: the tilt sets the inertial number through μ(I) and the contact pressure is
the layer's weight), ``f`` (d at a tilt of 20°: a slower chute, a second inertial number), ``g`` (c under
a lid of 4 N/m instead of 10: the same imposed shear rate while the pressure doubles from the lid to the
bottom wall, so K varies with depth at a uniform γ̇), ``h`` (c with walls 1.5 times as fast: a uniform γ̇
of about 30 1/s, so K is larger than c's, about 1.7 times, and varies with depth while γ̇ does not), or ``e`` (b's
cell, walls, gravity and load with a bidisperse bulk: 50:50 by area of diameters s̄ and
2 s̄, each ±10 %, no intruders, well mixed at t = 0: the release from which the mixture
segregates), see :mod:`popbal.dem.shear`. The run lives in
``validation/dem/runs/campaign/NAME/`` (NAME defaults to ``a_seed1`` etc.); calling
the same command with a longer ``--duration`` continues it from its latest restart
file. Progress (flow time, wall time, atom-steps/s) is printed at every checkpoint;
the results are ``NAME/results.npz`` and ``NAME/results.json``.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

from popbal.dem.shear import CHUTE, CONTROLLED, COUETTE, KOLMOGOROV, ShearCell
from popbal.dem.shear_run import read_state, run_shear

HERE = Path(__file__).resolve().parent
RUNS = HERE / "runs" / "campaign"
D = 6.6e-3

#: The geometries of the campaign: short name, LAMMPS geometry and its cell. c has b's cell and
#: load; its U sets the imposed shear rate 2U / y_top (y_top ≈ b's mean gap 172 mm + 1.5 s̄ between
#: the walls' centres) to b's measured interior mean, 19.9 1/s, so that its inertial number
#: (0.06–0.07 from the bottom to the top) matches b's interior mean, 0.065 (b_seed1). d's tilt is
#: the older chute's steady 21° (``popbal.dem.chute``), checked by a pilot of this bed (campaign.md); f is d at
#: 20°, the gentlest of the tilts piloted that stays steady (22° still speeds up, 23° accelerates: campaign.md).
#: g is c under a lighter lid, 4 N/m against the layer's weight of about 4.3 N/m: its inertial number runs
#: from about 0.08 at the bottom to 0.11 under the lid (c: 0.06–0.07), so K is untied from the uniform γ̇.
#: h is c with walls 1.5 times as fast (γ̇ ≈ 30 1/s, I about 1.5 times c's): K grows with γ̇, so its gradient grows
#: while γ̇ stays uniform. With g in the pool the drivers' pooled correlation stayed at 0.703, set by b's and the
#: chutes' tied profiles; with h it is 0.621 (campaign.md).
GEOMETRIES = {
    "a": {"geometry": KOLMOGOROV, "length": 40 * D, "height": 40 * D, "speed": 0.3},
    "b": {"geometry": COUETTE, "length": 40 * D, "height": 30 * D, "speed": 3.0, "pressure": 10.0},
    "c": {"geometry": CONTROLLED, "length": 40 * D, "height": 30 * D, "speed": 1.8, "pressure": 10.0},
    "g": {"geometry": CONTROLLED, "length": 40 * D, "height": 30 * D, "speed": 1.8, "pressure": 4.0},
    "h": {"geometry": CONTROLLED, "length": 40 * D, "height": 30 * D, "speed": 2.7, "pressure": 10.0},
    "d": {"geometry": CHUTE, "length": 40 * D, "height": 30 * D, "tilt": 21.0},
    "f": {"geometry": CHUTE, "length": 40 * D, "height": 30 * D, "tilt": 20.0},
    "e": {
        "geometry": COUETTE,
        "length": 40 * D,
        "height": 30 * D,
        "speed": 3.0,
        "pressure": 10.0,
        "polydispersity": 0.1,
        "large_ratio": 2.0,
        "large_area_fraction": 0.5,
    },
}

#: Geometries whose bulk is a mixture: they carry no intruders.
MIXTURES = ("e",)

#: Intruder size ratios of the campaign.
SIZES = (1.5, 2.0, 3.0, 4.0)


def campaign_cell(geometry: str, seed: int, intruders: tuple[float, ...] = SIZES) -> ShearCell:
    """The shear cell of the campaign for ``geometry`` (``a`` to ``e``), one intruder of each size (none in ``e``)."""
    if geometry not in GEOMETRIES:
        raise ValueError(f"geometry must be one of {sorted(GEOMETRIES)}, got {geometry!r}")
    if geometry in MIXTURES:
        intruders = ()
    return ShearCell(**GEOMETRIES[geometry], intruders=tuple((float(s), 1) for s in intruders), seed=seed)


def sizes(text: str) -> tuple[float, ...]:
    """``"1.5,2,3,4"`` → (1.5, 2.0, 3.0, 4.0)."""
    return tuple(float(item) for item in text.split(",") if item)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("geometry", choices=sorted(GEOMETRIES))
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--duration", type=float, required=True, help="total flow time to reach, s")
    parser.add_argument("--intruders", type=sizes, default=SIZES, help="size ratios, comma-separated (none in a mixture)")
    parser.add_argument("--name", default=None, help="run folder name (default GEOMETRY_seedN)")
    parser.add_argument("--sample-interval", type=float, default=0.04, help="s")
    parser.add_argument("--checkpoint-interval", type=float, default=10.0, help="s")
    parser.add_argument(
        "--lid-landing-speed", type=float, default=None,
        help="a new walled run's top wall falls onto the bed at about this speed, m/s (default: under its load alone, "
        "as the first runs did; campaign.md, 'The lid's first impact')",
    )  # fmt: skip
    args = parser.parse_args(argv)
    cell = campaign_cell(args.geometry, args.seed, args.intruders)
    name = args.name or f"{args.geometry}_seed{args.seed}"
    directory = RUNS / name
    state = read_state(directory)
    print(
        f"{name}: {cell.geometry}, {cell.n_grains} grains ({cell.n_large} large) + {cell.n_intruders} intruders + {cell.n_atoms - cell.n_grains - cell.n_intruders} wall disks, "
        f"dt = {cell.timestep:.3g} s; {'continuing from t = %.2f s' % state['time'] if state else 'new run'} "
        f"to {args.duration:g} s",
        flush=True,
    )
    start = time.perf_counter()

    def report(progress: dict[str, float]) -> None:
        print(
            f"{name}: t = {progress['time']:.2f} / {progress['target']:.2f} s flow, wall {progress['wall']:.0f} s, "
            f"{progress['atom_steps_per_second']:.3g} atom-steps/s, {time.strftime('%H:%M:%S')}",
            flush=True,
        )

    command = "python validation/dem/campaign.py " + shlex.join(sys.argv[1:] if argv is None else argv)
    path = run_shear(
        cell,
        args.duration,
        directory,
        sample_interval=args.sample_interval,
        checkpoint_interval=args.checkpoint_interval,
        report=report,
        lid_landing_speed=args.lid_landing_speed,
        command=command,
    )
    print(f"{name}: done, {path} ({time.perf_counter() - start:.0f} s wall in this call)", flush=True)


if __name__ == "__main__":
    main()
