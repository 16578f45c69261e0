"""Result containers of the intruder solvers."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from popbal.closures import SegregationParameters
from popbal.fields.kinematic import KinematicField


class OnField:
    """Mixin for results that keep the :class:`KinematicField` they were computed on as ``field``."""

    field: KinematicField

    @property
    def x(self) -> np.ndarray:
        """Cell centres along the belt, m, shape (nx,)."""
        return self.field.x

    @property
    def z(self) -> np.ndarray:
        """Cell centres normal to the belt, m, shape (nz,)."""
        return self.field.z


@dataclass(eq=False)
class IntruderDensity(OnField):
    """Intruder position densities on the (x, z, s) grid.

    Attributes
    ----------
    field : KinematicField
        The kinematics the densities were computed on.
    size_ratios : ndarray, shape (ns,)
        Intruder sizes s/s̄.
    params : SegregationParameters
        c, τ, closure and stress scaling used.
    density_xzs : ndarray, shape (nx, nz, ns)
        Position density P, 1/m², with ``∫ P dA = 1`` for every size; zero in inactive cells.
    residual : ndarray, shape (ns,)
        ``Σ|Q m| / Σ(|Q| m)``: net over gross probability exchange of the returned state.
    solve_time : ndarray, shape (ns,)
        Wall time per size, s.
    info : dict
        Solver-specific diagnostics.
    """

    field: KinematicField
    size_ratios: np.ndarray
    params: SegregationParameters
    density_xzs: np.ndarray
    residual: np.ndarray
    solve_time: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)
    scalar: bool = False

    @property
    def density(self) -> np.ndarray:
        """P, 1/m²: shape (nx, nz) for one size ratio, (nx, nz, ns) for a sequence."""
        return self.density_xzs[..., 0] if self.scalar else self.density_xzs

    @property
    def size_ratio(self) -> float | np.ndarray:
        """s/s̄ as given: a float for one size, an array for a sequence."""
        return float(self.size_ratios[0]) if self.scalar else self.size_ratios

    def total_probability(self) -> np.ndarray:
        """``∫ P dA`` per size (dimensionless), shape (ns,)."""
        return np.einsum("ijk,ij->k", self.density_xzs, self.field.grid.cell_area * self.field.mask)

    def select(self, k: int) -> np.ndarray:
        """Density of the k-th size, 1/m², shape (nx, nz)."""
        return self.density_xzs[..., k]
