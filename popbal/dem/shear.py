r"""A periodic 2D shear cell in LAMMPS in which the segregation drivers ∇·K, ∇p and ∇γ̇ are not collinear.

Four geometries, chosen by :attr:`ShearCell.geometry`:

``"gravity-free shear"`` (:data:`KOLMOGOROV`)
    No gravity; the box is periodic in x and z (``length`` × ``height``). A body force
    on every grain relaxes the mean velocity of its horizontal bin towards the target
    profile ū(z) = U sin(2π z / H),

    .. math:: f_{x,i} = m_i\,\big(U \sin(2\pi z_i / H) - \bar u_{\mathrm{bin}(i)}\big) / \tau_r,

    (LAMMPS ``compute chunk/spread/atom`` of a per-step ``fix ave/chunk``), so the
    fluctuations about the bin mean are not damped. γ̇ ∝ |cos| and K vary with z while
    the total normal stress is uniform (no body force along z).

``"gravity uniform shear"`` (:data:`COUETTE`)
    Gravity along −z, normal to two rough walls (rows of touching disks of the mean
    diameter): the bottom wall moves at −U, the top one at +U and carries the confining
    pressure ``pressure`` (``fix aveforce`` on the rigid row, free to move along z). The
    shear stress is uniform, the pressure lithostatic, and the shear rate nearly uniform
    when ``pressure`` is not small against the weight of the layer.

``"gravity controlled shear"`` (:data:`CONTROLLED`)
    The walls, gravity and top-wall load of the Couette cell plus the body force of the
    gravity-free cell, relaxing each bin's mean velocity towards the linear profile between
    the walls' velocities,

    .. math:: \bar u(y) = U\,(2 y / y_{\mathrm{top}} - 1),

    with y the LAMMPS height above the bottom wall's centres and y_top the top wall's
    current mean centre height (``xcm(wall_top,y)``, so the target follows the gap as the
    layer dilates): the "controlled-velocity" method of Jing et al. (2021). The shear rate
    is uniform, 2U / y_top, by construction, while the pressure and with it the kinetic
    stress vary with depth, so ∇γ̇ ≈ 0 while ∇p and ∇·K are not.

``"tilted chute"`` (:data:`CHUTE`)
    The Couette cell's rough bottom wall, at rest, and **no top wall**: a layer of nominal
    depth ``height`` with a free surface, under gravity tilted by ``tilt`` (components
    g sin θ along +x, down the slope, and −g cos θ along z). The tilt sets the inertial
    number through μ(I); the pressure is the layer's weight, measured as the contact stress
    and to be compared with the lithostatic ρ g cos θ ∫ φ dz. No body force: ``speed``,
    ``pressure`` and ``relaxation_time`` do not enter (nor the record). The bins reach
    :data:`CHUTE_HEADROOM` × ``height`` above the wall, and the box's top shrink-wraps, so the
    surface may dilate and grains saltate. The record's ``gap`` of a frame is the layer's
    depth to its free surface (:func:`popbal.dem.shear_sampling.free_surface`).

The bulk is one population of diameters uniform within ±``polydispersity`` of ``diameter``,
or, with ``large_area_fraction`` > 0, a **bidisperse mixture**: small grains of mean diameter
``diameter`` and large ones of mean ``large_ratio × diameter``, each spread uniformly by
±``polydispersity`` of its own mean, ``large_area_fraction`` of the bulk's disk area large,
the two kinds assigned at random to the sites of the initial lattice (well mixed at t = 0).
Both kinds are atom type 2; a grain is large when its diameter exceeds
``√large_ratio × diameter`` (:attr:`ShearCell.large_threshold`).

Atom types: 1 bottom wall, 2 bulk grains, 3 intruders (as in the chute), 4 top wall.
LAMMPS y is popbal's z; in the walled cells and the chute z = 0 at the tops of the bottom
wall disks (their centres are at y = 0). Contacts are the cell's
(:func:`popbal.dem.script.contact_model`).

The gravity-free box starts larger by the factor ``ShearCell.start_scale`` and is
compressed affinely to ``length`` × ``height`` by :data:`COMPRESSION_TIME` of flow
before the drive is switched on (:func:`compression_commands`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np

from popbal.checks import require_positive
from popbal.dem.cell import GRAVITY, IntruderSet, _intruder_set, require_granular_parameters
from popbal.dem.script import BELT as WALL_BOTTOM
from popbal.dem.script import BULK, INTRUDER, contact_model
from popbal.errors import InputError

#: The four geometries.
KOLMOGOROV, COUETTE, CONTROLLED, CHUTE = GEOMETRIES = (
    "gravity-free shear",
    "gravity uniform shear",
    "gravity controlled shear",
    "tilted chute",
)

#: Height of the chute's bins above its bottom wall, in nominal layer depths (the walled cells': 1.25).
CHUTE_HEADROOM = 1.5

#: Fields of :class:`ShearCell` that only the chute uses (``tilt``), and those it does not (the drive's).
CHUTE_ONLY, NOT_IN_CHUTE = ("tilt",), ("speed", "pressure", "relaxation_time")

#: Atom type of the top wall of the Couette cell.
WALL_TOP = 4

#: Minimum distance between two intruders' centres at the start, in diameters of the larger one.
INTRUDER_SPACING = 5.0

#: Bulk grains of each kind of a mixture whose tracks are sampled (:attr:`ShearCell.tracer_ids`).
TRACERS = 32

#: Flow time over which the gravity-free box is compressed to its final size, s.
COMPRESSION_TIME = 0.5

#: File names of the deck and the data file in a run directory.
SHEAR_INPUT, SHEAR_DATA = "shear.in", "shear.data"


@dataclass(frozen=True)
class ShearCell:
    """A periodic 2D shear cell of polydisperse disks with intruders.

    Attributes
    ----------
    geometry : str
        :data:`KOLMOGOROV`, :data:`COUETTE`, :data:`CONTROLLED` or :data:`CHUTE`.
    length : float
        Periodic length along x, m.
    height : float
        Period along z (gravity-free), nominal gap between the wall surfaces (walled cells) or
        nominal depth of the layer above the wall's surface (chute), m; with ``packing_fraction``
        it sets the number of grains.
    speed : float
        U, m/s: amplitude of the target profile (gravity-free), or speed of each wall (and the
        target's value at the walls in the controlled cell).
    pressure : float
        Confining pressure on the top wall (walled cells), N/m (force per length in 2D).
    relaxation_time : float
        τ_r of the body force (gravity-free and controlled cells), s.
    diameter : float
        Mean bulk diameter s̄, m.
    polydispersity : float
        Half-width of the uniform distribution of bulk diameters, relative to the mean (in a
        mixture, of each kind's diameters relative to that kind's mean).
    areal_density : float
        Mass per disk area, kg/m².
    stiffness, restitution, friction, rolling_friction : float
        Contact parameters, as for :class:`popbal.dem.DEMCell`.
    packing_fraction : float
        Area fraction that turns ``length × height`` into a number of grains.
    timestep_fraction : float
        Time step over the binary contact time of two mean grains.
    intruders : tuple of IntruderSet
        Intruders (atom type 3), placed at random ≥ :data:`INTRUDER_SPACING` diameters of
        the larger of each pair apart.
    bin_width : float
        Target width of the horizontal bins of the drive and of the profiles, m.
    seed : int
        Seed of the diameters and positions.
    large_ratio : float
        Mean diameter of the large grains of a bidisperse bulk over ``diameter`` (> 1, and
        large enough that the two kinds' diameter ranges do not overlap); 1 without a mixture.
    large_area_fraction : float
        Share of the bulk's disk area in large grains, in (0, 1); 0 (the default) for the
        one-population bulk, whose cell, deck and record are then those without these options.
    tilt : float
        Inclination θ of the chute's base, degrees in (0, 90); only the chute uses it (the other
        geometries' records leave it out).
    """

    geometry: str = KOLMOGOROV
    length: float = 40 * 6.6e-3
    height: float = 40 * 6.6e-3
    speed: float = 0.3
    pressure: float = 4.0
    relaxation_time: float = 0.01
    diameter: float = 6.6e-3
    polydispersity: float = 0.2
    areal_density: float = 920.0 * 3.0e-3
    stiffness: float = 400.0
    restitution: float = 0.5
    friction: float = 0.5
    rolling_friction: float = 0.1
    packing_fraction: float = 0.75
    timestep_fraction: float = 1.0 / 30.0
    intruders: tuple[IntruderSet, ...] = field(default_factory=tuple)
    bin_width: float = 6.6e-3
    seed: int = 1
    large_ratio: float = 1.0
    large_area_fraction: float = 0.0
    tilt: float = 21.0

    def __post_init__(self) -> None:
        if self.geometry not in GEOMETRIES:
            raise ValueError(f"geometry must be one of {GEOMETRIES}, got {self.geometry!r}")
        for name in ("length", "height", "speed", "pressure", "relaxation_time", "diameter", "areal_density", "stiffness", "bin_width"):
            require_positive(name, getattr(self, name))
        # only the chute is tilted; the shared check wants a tilt
        require_granular_parameters(SimpleNamespace(**{**asdict(self), "tilt": self.tilt if self.is_chute else 45.0}))
        if int(self.seed) != self.seed or self.seed < 1:
            raise ValueError(f"seed must be a positive integer, got {self.seed!r}")
        object.__setattr__(self, "intruders", tuple(_intruder_set(item) for item in self.intruders))
        _require_mixture(self.large_ratio, self.large_area_fraction, self.polydispersity)
        if min(self.length, self.height) < 4 * self.largest_diameter or self.n_grains < 10:
            raise ValueError(
                f"the cell ({self.length:g} m × {self.height:g} m) is too small for grains of "
                f"{self.largest_diameter:g} m (it needs 4 of their diameters each way)"
            )

    @property
    def gravity_free(self) -> bool:
        """Whether this is the gravity-free (Kolmogorov) geometry."""
        return self.geometry == KOLMOGOROV

    @property
    def is_chute(self) -> bool:
        """Whether this is the tilted chute (a free surface, no top wall)."""
        return self.geometry == CHUTE

    @property
    def has_top_wall(self) -> bool:
        """Whether the cell has a top wall (the Couette and controlled cells)."""
        return self.geometry in (COUETTE, CONTROLLED)

    @property
    def gravity_vector(self) -> tuple[float, float]:
        """Direction of gravity in popbal's axes (x, z): (sin θ, −cos θ) in the chute, (0, −1) in the walled cells."""
        angle = math.radians(self.tilt) if self.is_chute else 0.0
        return math.sin(angle), -math.cos(angle)

    @property
    def is_mixture(self) -> bool:
        """Whether the bulk is a bidisperse mixture (``large_area_fraction`` > 0)."""
        return self.large_area_fraction > 0

    @property
    def largest_diameter(self) -> float:
        """Largest grain or intruder diameter, m."""
        bulk = (1.0 + self.polydispersity) * self.large_ratio if self.is_mixture else 1.0 + self.polydispersity
        return self.diameter * max([bulk, *self.intruder_ratios])

    @property
    def large_threshold(self) -> float:
        """Diameter above which a bulk grain of a mixture is large: √large_ratio × ``diameter``, m."""
        return math.sqrt(self.large_ratio) * self.diameter

    @property
    def intruder_ratios(self) -> np.ndarray:
        """Size ratio of every intruder, in the order of their atom ids."""
        return np.array([item.size_ratio for item in self.intruders for _ in range(item.count)], dtype=float)

    @property
    def n_intruders(self) -> int:
        """Total number of intruders."""
        return sum(item.count for item in self.intruders)

    @property
    def n_wall(self) -> int:
        """Number of disks in each wall row (0 without walls; the chute has the bottom row only)."""
        return 0 if self.gravity_free else max(round(self.length / self.diameter), 2)

    @property
    def grain_area(self) -> float:
        """Mean area of a bulk disk (of a small one in a mixture), m²."""
        return math.pi / 4 * self.diameter**2 * (1 + self.polydispersity**2 / 3)

    @property
    def n_grains(self) -> int:
        """Number of bulk grains: the area at ``packing_fraction`` less the intruders' area."""
        if self.is_mixture:
            return self.n_small + self.n_large
        return round(self._bulk_area / self.grain_area)

    @property
    def n_large(self) -> int:
        """Number of large bulk grains (0 without a mixture)."""
        if not self.is_mixture:
            return 0
        return round(self.large_area_fraction * self._bulk_area / (self.grain_area * self.large_ratio**2))

    @property
    def tracer_ids(self) -> np.ndarray:
        """Atom ids of a mixture's tracked bulk grains: the first :data:`TRACERS` small ones, then as many large ones.

        The data file lists the bottom wall, the small grains, the large ones, the intruders and
        the top wall (:func:`initial_grains`); the grains' sites are in random order. Empty without a mixture.
        """
        if not self.is_mixture:
            return np.zeros(0, int)
        first_large = self.n_wall + self.n_small + 1
        return np.concatenate(
            [self.n_wall + 1 + np.arange(min(TRACERS, self.n_small)), first_large + np.arange(min(TRACERS, self.n_large))]
        )

    @property
    def n_small(self) -> int:
        """Number of small bulk grains (all bulk grains without a mixture)."""
        if not self.is_mixture:
            return self.n_grains
        return round((1 - self.large_area_fraction) * self._bulk_area / self.grain_area)

    @property
    def _bulk_area(self) -> float:
        """Disk area of the bulk: the area at ``packing_fraction`` less the intruders', m²."""
        intruder_area = float(np.sum(math.pi / 4 * (self.intruder_ratios * self.diameter) ** 2))
        return self.packing_fraction * self.length * self.height - intruder_area

    @property
    def n_atoms(self) -> int:
        """Walls, bulk grains and intruders."""
        return (2 if self.has_top_wall else 1) * self.n_wall + self.n_grains + self.n_intruders

    @property
    def grain_mass(self) -> float:
        """Mass of a mean grain, kg."""
        return self.areal_density * math.pi / 4 * self.diameter**2

    @property
    def contact_time(self) -> float:
        """Duration of a binary contact of two mean grains, s."""
        return math.sqrt(0.5 * self.grain_mass / self.stiffness) * math.hypot(math.pi, math.log(self.restitution))

    @property
    def timestep(self) -> float:
        """Integration time step, s."""
        return self.timestep_fraction * self.contact_time

    @property
    def wavenumber(self) -> float:
        """2π / H of the target profile, 1/m."""
        return 2 * math.pi / self.height

    @property
    def n_bins(self) -> int:
        """Number of horizontal bins (over H, over 1.25 H above the bottom wall, or over :data:`CHUTE_HEADROOM` H in the chute)."""
        extent = self.height if self.gravity_free else (CHUTE_HEADROOM if self.is_chute else 1.25) * self.height
        return max(round(extent / self.bin_width), 2)

    @property
    def z_edges(self) -> np.ndarray:
        """Edges of the horizontal bins in popbal's z, m."""
        extent = self.height if self.gravity_free else self.n_bins * self.height / round(self.height / self.bin_width)
        return np.linspace(0.0, extent, self.n_bins + 1)

    @property
    def z_offset(self) -> float:
        """LAMMPS y of popbal's z = 0, m (the tops of the bottom wall disks, or 0)."""
        return 0.0 if self.gravity_free else 0.5 * self.diameter

    def to_dict(self) -> dict[str, Any]:
        """Parameters and derived quantities, for provenance records."""
        record = asdict(self)
        record["intruders"] = [asdict(item) for item in self.intruders]
        record.update(n_grains=self.n_grains, n_wall=self.n_wall, timestep=self.timestep, contact_time=self.contact_time)
        if self.is_mixture:
            record.update(n_small=self.n_small, n_large=self.n_large)
        else:  # the record of a one-population bulk is that of the cells run before mixtures existed
            del record["large_ratio"], record["large_area_fraction"]
        for name in NOT_IN_CHUTE if self.is_chute else CHUTE_ONLY:  # the other cells' records are those run before the chute
            del record[name]
        return record


def _require_mixture(large_ratio: float, large_area_fraction: float, polydispersity: float) -> None:
    """Check the bidisperse-bulk options of :class:`ShearCell`.

    Raises
    ------
    InputError
        A fraction outside [0, 1), a ratio without a fraction, or two kinds whose diameter ranges overlap.
    """
    if not 0 <= large_area_fraction < 1:
        raise InputError(f"large_area_fraction must lie in [0, 1) (0: no mixture), got {large_area_fraction!r}")
    if large_area_fraction == 0:
        if large_ratio != 1:
            raise InputError(f"large_ratio = {large_ratio!r} needs large_area_fraction > 0; give both or neither")
        return
    if not math.isfinite(large_ratio) or large_ratio * (1 - polydispersity) <= 1 + polydispersity:
        raise InputError(
            f"large_ratio = {large_ratio!r} with polydispersity {polydispersity:g}: the large grains' diameters must all "
            f"exceed the small ones' (large_ratio > (1 + p) / (1 - p) = {(1 + polydispersity) / (1 - polydispersity):.4g}); "
            "raise large_ratio or lower polydispersity"
        )


def place_intruders(cell: ShearCell, rng: np.random.Generator, tries: int = 2000) -> np.ndarray:
    """Intruder centres (x, z) in the final cell, m: random, each pair ≥ 5 diameters of the larger apart.

    x (and z in the gravity-free cell) are periodic; in the walled cells and the chute each
    centre keeps half its diameter plus 1.5 mean diameters from the wall surfaces (from the
    bottom wall and the nominal surface in the chute). Largest first.

    Raises
    ------
    ValueError
        If no placement is found (the cell is too small for the intruders).
    """
    ratios = cell.intruder_ratios
    order = np.argsort(-ratios, kind="stable")
    centres = np.zeros((ratios.size, 2))
    period = np.array([cell.length, cell.height if cell.gravity_free else np.inf])
    for _ in range(20):
        placed: list[int] = []
        for i in order:
            margin = 0.0 if cell.gravity_free else (0.5 * ratios[i] + 1.5) * cell.diameter
            for _ in range(tries):
                trial = np.array([rng.uniform(0, cell.length), rng.uniform(margin, cell.height - margin)])
                gap = np.abs(centres[placed] - trial)
                gap = np.minimum(gap, period - gap)
                need = INTRUDER_SPACING * cell.diameter * np.maximum(ratios[placed], ratios[i])
                if np.all(np.hypot(gap[:, 0], gap[:, 1]) >= need):
                    centres[i] = trial
                    placed.append(int(i))
                    break
            else:
                break
        if len(placed) == ratios.size:
            return centres
    raise ValueError(
        f"intruders {ratios.tolist()} do not fit {INTRUDER_SPACING:g} diameters apart in a "
        f"{cell.length:g} m × {cell.height:g} m cell; enlarge it"
    )


def initial_grains(cell: ShearCell) -> dict[str, np.ndarray]:
    """Initial disks (LAMMPS axes, m): walls, bulk grains on a loose square lattice, intruders.

    The lattice spacing is 1.05 of the largest bulk diameter; the sites are spread over the
    cell stretched by a factor (both ways in the gravity-free cell, which is compressed
    back affinely; along z in the Couette cell, which the top wall compacts) large enough
    that the sites clear of the intruders hold every grain.

    The chute has no top wall; its box reaches :data:`CHUTE_HEADROOM` nominal depths above the
    bottom wall, or 2 s̄ above the lattice if that is higher (and shrink-wraps above, see
    :func:`setup_commands`).

    Returns
    -------
    dict with ``kind``, ``diameter``, ``x``, ``y`` (arrays: bottom wall, bulk, intruders, top wall)
    and the 0-d arrays ``scale`` (stretch factor), ``box`` (x_lo, x_hi, y_lo, y_hi of the box).
    """
    rng = np.random.default_rng(cell.seed)
    d = cell.diameter
    ratios = cell.intruder_ratios
    centres = place_intruders(cell, rng)
    spacing = 1.05 * d * (1 + cell.polydispersity)
    if cell.is_mixture:
        spacing *= cell.large_ratio
    scale = 1.0
    for _ in range(400):
        sx_len = cell.length * (scale if cell.gravity_free else 1.0)
        sz_len = cell.height * scale
        nx, nz = max(int(sx_len // spacing), 1), max(int(sz_len // spacing), 1)
        xs, zs = (np.arange(nx) + 0.5) * sx_len / nx, (np.arange(nz) + 0.5) * sz_len / nz
        if min(sx_len / nx, sz_len / nz) >= spacing:
            sx, sz = (a.ravel() for a in np.meshgrid(xs, zs, indexing="xy"))
            ix = centres[:, 0] * (scale if cell.gravity_free else 1.0)
            iz = centres[:, 1] * scale
            free = np.ones(sx.size, bool)
            for px, pz, ratio in zip(ix, iz, ratios):
                gx = np.abs(sx - px)
                gx = np.minimum(gx, sx_len - gx)
                gz = np.abs(sz - pz)
                if cell.gravity_free:
                    gz = np.minimum(gz, sz_len - gz)
                free &= np.hypot(gx, gz) >= 0.5 * ratio * d + 0.5 * spacing
            if free.sum() >= cell.n_grains:
                break
        scale *= 1.01
    else:  # pragma: no cover - the stretch grows until the sites suffice
        raise RuntimeError("could not place the grains")
    chosen = rng.permutation(np.flatnonzero(free))[: cell.n_grains]
    bulk_d = d * rng.uniform(1 - cell.polydispersity, 1 + cell.polydispersity, cell.n_grains)
    bulk_d[cell.n_small :] *= cell.large_ratio  # the sites are in random order: the kinds start well mixed
    y0 = cell.z_offset + (0.0 if cell.gravity_free else 0.1 * d)
    wall_x = (np.arange(cell.n_wall) + 0.5) * cell.length / max(cell.n_wall, 1)
    top_y = y0 + sz_len + 0.5 * d + 0.6 * cell.largest_diameter
    n_top = cell.n_wall if cell.has_top_wall else 0
    kind = np.concatenate(
        [np.full(cell.n_wall, WALL_BOTTOM), np.full(cell.n_grains, BULK), np.full(ratios.size, INTRUDER), np.full(n_top, WALL_TOP)]
    )
    diameter = np.concatenate([np.full(cell.n_wall, d), bulk_d, ratios * d, np.full(n_top, d)])
    x = np.concatenate([wall_x, sx[chosen], ix, wall_x[:n_top]])
    y = np.concatenate([np.zeros(cell.n_wall), y0 + sz[chosen], y0 + iz, np.full(n_top, top_y)])
    if cell.gravity_free:
        box = (0.0, sx_len, 0.0, sz_len)
    elif cell.is_chute:
        box = (0.0, cell.length, -d, max(top_y, cell.z_offset + cell.z_edges[-1]) + 2 * d)
    else:
        box = (0.0, cell.length, -d, top_y + 2 * d)
    return {"kind": kind, "diameter": diameter, "x": x, "y": y, "scale": np.array(scale), "box": np.array(box)}


def data_file(cell: ShearCell) -> str:
    """A LAMMPS data file (``atom_style sphere``) of the initial disks."""
    grains = initial_grains(cell)
    x_lo, x_hi, y_lo, y_hi = grains["box"]
    lines = [
        "popbal DEM shear cell: bottom wall (type 1), bulk grains (2), intruders (3), top wall (4)",
        "",
        f"{grains['kind'].size} atoms",
        "4 atom types",
        "",
        f"{x_lo:.10g} {x_hi:.10g} xlo xhi",
        f"{y_lo:.10g} {y_hi:.10g} ylo yhi",
        "-0.5 0.5 zlo zhi",
        "",
        "Atoms # sphere",
        "",
    ]
    lines += [
        f"{i + 1} {kind} {diameter:.10g} {cell.areal_density:.10g} {x:.10g} {y:.10g} 0"
        for i, (kind, diameter, x, y) in enumerate(zip(grains["kind"], grains["diameter"], grains["x"], grains["y"]))
    ]
    return "\n".join(lines) + "\n"


def setup_commands(cell: ShearCell, source: str) -> list[str]:
    """Commands that read the disks and set up contacts, integration and the stress sampling.

    Parameters
    ----------
    cell : ShearCell
    source : str
        ``"read_data FILE"`` for a new run or ``"read_restart FILE"`` to continue one. The pair
        style and its coefficients are given in both cases: LAMMPS 22 Jul 2025 restores
        ``pair_style granular`` from a restart file but computes no contact forces with it (the
        grains fly freely), while a re-issued pair style takes the stored contact history back
        ("Resetting peratom fix info from restart file: NEIGH_HISTORY").
    """
    fresh = source.startswith("read_data")
    d = cell.diameter
    model = contact_model(cell)
    walls = (
        []
        if cell.gravity_free
        else [f"neigh_modify exclude type {WALL_BOTTOM} {WALL_BOTTOM}"]
        if cell.is_chute
        else [
            f"neigh_modify exclude type {WALL_BOTTOM} {WALL_BOTTOM}",
            f"neigh_modify exclude type {WALL_TOP} {WALL_TOP}",
            f"neigh_modify exclude type {WALL_BOTTOM} {WALL_TOP}",
        ]
    )
    return [
        "units si",
        "dimension 2",
        "atom_style sphere",
        "atom_modify map array",
        f"boundary p {'p' if cell.gravity_free else 'fm'} p",
        "newton off",
        source,
        *([f"set type * density/disc {cell.areal_density:.10g}"] if fresh else []),
        "pair_style granular",
        f"pair_coeff * * {model}",
        "comm_modify vel yes",
        f"group wall_bottom type {WALL_BOTTOM}",
        f"group wall_top type {WALL_TOP}",
        f"group bulk type {BULK}",
        f"group grains type {BULK} {INTRUDER}",
        f"neighbor {0.3 * d:.10g} bin",
        "neigh_modify delay 0 every 1 check yes",
        *walls,
        f"timestep {cell.timestep:.10g}",
        "fix integrate grains nve/sphere disc",
        "thermo_style custom step time atoms ke",
        "thermo 0",
    ]


def compression_commands(cell: ShearCell) -> list[str]:
    """Commands that compress a new gravity-free box affinely to its final size (none for the other cells)."""
    if not cell.gravity_free:
        return []
    return [f"fix squeeze all deform 1 x final 0 {cell.length:.10g} y final 0 {cell.height:.10g} remap x"]


def body_force_commands(cell: ShearCell, bins: str, target: str) -> list[str]:
    """Commands of the body force that relaxes each horizontal bin's mean velocity towards ``target``.

    f_x,i = m_i (ū(y_i) − ū_bin(i)) / τ_r, with the bin means of a per-step ``fix ave/chunk``
    spread back to the atoms, so the fluctuations about the bin mean are not damped.

    Parameters
    ----------
    cell : ShearCell
    bins : str
        Arguments of ``compute chunk/atom`` that define the horizontal bins.
    target : str
        LAMMPS expression of the target velocity ū(y), m/s.
    """
    return [
        f"compute bins grains chunk/atom {bins}",
        "fix ubin grains ave/chunk 1 1 1 bins vx",
        "compute uspread grains chunk/spread/atom bins f_ubin[3]",
        f"variable fdrive atom mass*({target}-c_uspread)/{cell.relaxation_time:.10g}",
        "fix drive grains addforce v_fdrive 0.0 0.0",
    ]


def wall_commands(cell: ShearCell, fresh: bool) -> list[str]:
    """Commands of gravity along −z, the moving rough walls at ∓U and the top wall's load.

    Parameters
    ----------
    cell : ShearCell
        A walled cell (:data:`COUETTE` or :data:`CONTROLLED`).
    fresh : bool
        Whether the walls must be set in motion (a new run; a restart keeps the velocities).
    """
    force = -cell.pressure * cell.length / cell.n_wall
    return [
        f"fix gravity grains gravity {GRAVITY} vector 0 -1 0",
        f"fix bottom wall_bottom move linear {-cell.speed:.10g} 0 0 units box",
        "fix top_x wall_top setforce 0.0 NULL 0.0",
        f"fix confine wall_top aveforce NULL {force:.10g} NULL",
        "fix top_integrate wall_top nve",
        *([f"velocity wall_top set {cell.speed:.10g} 0 0 units box"] if fresh else []),
    ]


def lid_settle(cell: ShearCell, landing_speed: float) -> tuple[list[str], float]:
    """Commands that slow a new walled run's top wall while it falls onto the loose bed, and for how long.

    The top wall starts above the loose initial lattice (:func:`initial_grains`) and falls under its load
    (``fix aveforce``, F = pressure × length / disks per disk) with nothing to slow it: in the bidisperse cell it
    struck the bed at 4.6–4.8 m/s and pushed a grain through the bottom wall (``validation/dem/lid_impact.py``).
    A viscous drag γ v on each of its disks, γ = F / ``landing_speed``, caps its speed near ``landing_speed``;
    it is removed (``unfix lid_settle``) after twice the time the wall needs to fall from its start to the
    nominal gap at that speed.

    Parameters
    ----------
    cell : ShearCell
        A walled cell (:data:`COUETTE` or :data:`CONTROLLED`).
    landing_speed : float
        Terminal speed of the falling wall, m/s (> 0).

    Returns
    -------
    commands : list of str
        ``fix lid_settle wall_top viscous γ``.
    duration : float
        Flow time after which the drag is removed, s.

    >>> cell = ShearCell(geometry=COUETTE, length=12 * 6.6e-3, height=8 * 6.6e-3, pressure=2.0)
    >>> commands, duration = lid_settle(cell, 0.5)
    >>> commands[0].split()[:4], round(duration, 2)
    (['fix', 'lid_settle', 'wall_top', 'viscous'], 0.16)
    """
    if not cell.has_top_wall:
        raise InputError(f"the {cell.geometry} cell has no top wall to slow")
    landing_speed = require_positive("landing_speed", landing_speed)
    load = cell.pressure * cell.length / cell.n_wall
    grains = initial_grains(cell)
    fall = float(grains["y"][grains["kind"] == WALL_TOP].max()) - (cell.z_offset + cell.height)
    return [f"fix lid_settle wall_top viscous {load / landing_speed:.10g}"], 2.0 * max(fall, 0.0) / landing_speed


def chute_commands(cell: ShearCell) -> list[str]:
    """Commands of the chute's gravity, tilted by θ: (g sin θ, −g cos θ) in (x, z).

    The bottom wall is not integrated (it is in no integrating group) and stays at rest.
    """
    gx, gz = cell.gravity_vector
    return [f"fix gravity grains gravity {GRAVITY} vector {gx:.10g} {gz:.10g} 0"]


def drive_commands(cell: ShearCell, fresh: bool) -> list[str]:
    """Commands of the drive of ``cell.geometry`` (see the module docstring).

    The body force towards U sin(2πz/H) (gravity-free), gravity with the moving walls and
    their load (Couette), or both, the body force then towards the linear profile between
    the walls' velocities (controlled); the controlled cell's bins are those of the
    profiles (:attr:`ShearCell.z_edges`), fixed in the box while the top wall moves. The
    chute's drive is its tilted gravity alone (:func:`chute_commands`).

    Parameters
    ----------
    cell : ShearCell
    fresh : bool
        Whether the walls must be set in motion (a new run; a restart keeps the velocities).
    """
    if cell.gravity_free:
        bins = f"bin/1d y lower {1.0 / cell.n_bins:.12g} units reduced"
        return body_force_commands(cell, bins, f"{cell.speed:.10g}*sin({cell.wavenumber:.10g}*y)")
    if cell.is_chute:
        return chute_commands(cell)
    walls = wall_commands(cell, fresh)
    if cell.geometry == COUETTE:
        return walls
    edges = cell.z_edges + cell.z_offset
    bins = f"bin/1d y {edges[0]:.10g} {edges[1] - edges[0]:.10g} units box bound y {edges[0]:.10g} {edges[-1]:.10g}"
    return walls + body_force_commands(cell, bins, f"{cell.speed:.10g}*(2*y/xcm(wall_top,y)-1)")


def stress_commands(steps_per_sample: int) -> list[str]:
    """2D constraint and the per-atom contact stress, averaged (``fix ave/atom``) on multiples of ``steps_per_sample``."""
    return [
        "fix plane all enforce2d",
        "compute stress grains stress/atom NULL pair",
        f"fix stress grains ave/atom 1 1 {steps_per_sample} c_stress[1] c_stress[2] c_stress[4]",
    ]
