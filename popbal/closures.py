r"""Closures of the segregation theory: kinetic-stress scaling, segregation velocity, diffusivity.

.. math::
    \hat u = \mp\frac{1 - f}{c}\, \nabla\cdot K, \qquad
    D = f\, \tau\, \frac{\operatorname{tr} K}{2}, \qquad
    f = \frac{\bar s_H}{s}

(MODEL.md §§2–3). The sign is a choice of :class:`KineticStressSegregation`:
``towards="lower"`` (the default, popbal's reading, after the first author's later
code: large grains move down the kinetic-pressure gradient) or ``towards="higher"``
(the paper's eq. 2.7 read literally with its compression-positive σ_k).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol, get_args

import numpy as np

from popbal.checks import require_choice, require_positive

#: The two intruder closures: ``fick`` (well-mixed, default) and ``ito`` (naive kicks).
Closure = Literal["fick", "ito"]
CLOSURES: tuple[str, ...] = get_args(Closure)

#: The paper's drag rate c (1/s) and velocity correlation time τ (s).
DEFAULT_DRAG_RATE = 22.0
DEFAULT_CORRELATION_TIME = 1e-3


class StressScaling(Protocol):
    """Kinetic-stress fraction ``f(s, s̄_H)`` carried by grains of size ``s``."""

    def __call__(self, size: np.ndarray | float, harmonic_mean_size: np.ndarray | float) -> np.ndarray | float:
        """Return f (dimensionless) for sizes and harmonic-mean sizes in the same unit."""
        ...


@dataclass(frozen=True)
class HarmonicScaling:
    """The paper's scaling ``f = s̄_H / s`` (default)."""

    def __call__(self, size: np.ndarray | float, harmonic_mean_size: np.ndarray | float) -> np.ndarray | float:
        return harmonic_mean_size / size


@dataclass(frozen=True)
class PowerLawScaling:
    """``f = (s̄_H / s)^α``; ``α = 1`` is the paper's scaling, ``α = 0`` switches segregation off."""

    exponent: float = 1.0

    def __call__(self, size: np.ndarray | float, harmonic_mean_size: np.ndarray | float) -> np.ndarray | float:
        return (harmonic_mean_size / size) ** self.exponent


#: Where grains larger than the mean (f < 1) go along ∇·K.
Direction = Literal["lower", "higher"]
DIRECTIONS: tuple[str, ...] = get_args(Direction)


@dataclass(frozen=True)
class KineticStressSegregation:
    """Segregation velocity driven by the kinetic stress: ``û = ∓(1 − f) ∇·K / c``.

    Parameters
    ----------
    towards : {"lower", "higher"}
        Where large grains (f < 1) go: ``"lower"`` kinetic stress (``û = −(1 − f)∇·K/c``,
        popbal's default and today's results) or ``"higher"`` (``û = +(1 − f)∇·K/c``, the
        paper's text taken literally). The DEM measurements of ``validation/dem`` bear on
        which holds; both stay available by name.

    Examples
    --------
    >>> float(KineticStressSegregation().velocity(1.0, 0.5, 2.0)), float(KineticStressSegregation("higher").velocity(1.0, 0.5, 2.0))
    (-0.25, 0.25)
    """

    towards: Direction = "lower"

    def __post_init__(self) -> None:
        require_choice("towards", self.towards, DIRECTIONS)

    @property
    def name(self) -> str:
        """Label for run records: ``kinetic_stress_towards_<direction>``."""
        return f"kinetic_stress_towards_{self.towards}"

    def velocity(self, kinetic_stress_divergence: np.ndarray | float, fraction: np.ndarray | float, c: float) -> np.ndarray:
        """``û`` (m/s) from ``∇·K`` (m/s², any component), f and the drag rate c (1/s)."""
        sign = -1.0 if self.towards == "lower" else 1.0
        return sign * (1.0 - np.asarray(fraction)) * np.asarray(kinetic_stress_divergence) / c


@dataclass(frozen=True)
class SegregationParameters:
    """Parameters shared by every solver.

    Attributes
    ----------
    c : float
        Drag rate between species, 1/s.
    tau : float
        Correlation time of the velocity fluctuations, s.
    closure : {"fick", "ito"}
        Form of the diffusion term (MODEL.md §3).
    scaling : StressScaling
        The kinetic-stress fraction f.
    segregation : KineticStressSegregation
        Form and sign of the segregation velocity.
    """

    c: float = DEFAULT_DRAG_RATE
    tau: float = DEFAULT_CORRELATION_TIME
    closure: Closure = "fick"
    scaling: StressScaling = HarmonicScaling()
    segregation: KineticStressSegregation = KineticStressSegregation()

    def __post_init__(self) -> None:
        object.__setattr__(self, "c", require_positive("c (drag rate)", self.c))
        object.__setattr__(self, "tau", require_positive("tau (correlation time)", self.tau))
        require_choice("closure", self.closure, CLOSURES)
        if not callable(self.scaling):
            raise TypeError(f"scaling must be callable f(size, harmonic_mean_size), got {self.scaling!r}")
        if not isinstance(self.segregation, KineticStressSegregation):
            raise TypeError(f"segregation must be a KineticStressSegregation, got {self.segregation!r}")

    def intruder_fraction(self, size_ratio: float) -> float:
        """f of one intruder of size ``size_ratio · s̄`` in a bed of size s̄ (s̄_H = s̄)."""
        ratio = require_positive("size_ratio", size_ratio)
        fraction = float(self.scaling(ratio, 1.0))
        if not np.isfinite(fraction) or fraction <= 0:
            raise ValueError(f"the stress scaling gave f = {fraction!r} for size ratio {ratio}; f must be > 0")
        return fraction


def segregation_velocity(kinetic_stress_divergence: np.ndarray, fraction: np.ndarray | float, c: float) -> np.ndarray:
    """Segregation velocity of the default closure, ``û = −(1 − f) ∇·K / c`` (towards lower K), m/s.

    Parameters
    ----------
    kinetic_stress_divergence : ndarray
        ``∇·K`` (any component or face-normal component), m/s².
    fraction : float or ndarray
        Kinetic-stress fraction f (dimensionless), broadcastable.
    c : float
        Drag rate, 1/s.
    """
    return KineticStressSegregation().velocity(kinetic_stress_divergence, fraction, c)


def diffusivity(kinetic_pressure: np.ndarray, fraction: np.ndarray | float, tau: float) -> np.ndarray:
    """Isotropic diffusivity ``D = f τ tr K / 2 = f τ p_k``, m²/s."""
    return fraction * tau * kinetic_pressure
