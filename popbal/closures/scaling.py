"""Kinetic-stress scalings ``f(s, s̄_H)``: the share of the bulk kinetic stress a grain of size s carries."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


class StressScaling(Protocol):
    """Kinetic-stress fraction ``f(s, s̄_H)`` carried by grains of size ``s``."""

    def __call__(self, size: np.ndarray | float, harmonic_mean_size: np.ndarray | float) -> np.ndarray | float:
        """Return f (dimensionless) for sizes and harmonic-mean sizes in the same unit."""
        ...


@dataclass(frozen=True)
class HarmonicScaling:
    """The paper's scaling ``f = s̄_H / s`` (default).

    Examples
    --------
    >>> HarmonicScaling()(2.0, 1.0)
    0.5
    """

    def __call__(self, size: np.ndarray | float, harmonic_mean_size: np.ndarray | float) -> np.ndarray | float:
        return harmonic_mean_size / size


@dataclass(frozen=True)
class PowerLawScaling:
    """``f = (s̄_H / s)^α``; ``α = 1`` is the paper's scaling, ``α = 0`` switches segregation off.

    Examples
    --------
    >>> PowerLawScaling(2.0)(2.0, 1.0)
    0.25
    """

    exponent: float = 1.0

    def __call__(self, size: np.ndarray | float, harmonic_mean_size: np.ndarray | float) -> np.ndarray | float:
        return (harmonic_mean_size / size) ** self.exponent
