r"""The parameters every solver shares, and the diffusivity of the fluctuations.

.. math::
    D = f\, \tau\, \frac{\operatorname{tr} K}{2}, \qquad f = \frac{\bar s_H}{s}

(MODEL.md §3). The segregation velocity is a closure object
(:mod:`popbal.closures.segregation`); :data:`DEFAULT_SEGREGATION` is the one the
DEM measurements support (README, "Does the theory hold?").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from popbal.checks import require_choice, require_positive
from popbal.closures.scaling import HarmonicScaling, StressScaling
from popbal.closures.segregation import KineticStressSegregation, SegregationClosure

#: The two intruder closures: ``fick`` (well-mixed, default) and ``ito`` (naive kicks).
Closure = Literal["fick", "ito"]
CLOSURES: tuple[str, ...] = get_args(Closure)

#: The paper's drag rate c (1/s) and velocity correlation time τ (s).
DEFAULT_DRAG_RATE = 22.0
DEFAULT_CORRELATION_TIME = 1e-3

#: The default segregation closure.
DEFAULT_SEGREGATION: SegregationClosure = KineticStressSegregation()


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
    segregation : SegregationClosure
        Form and sign of the segregation velocity (:mod:`popbal.closures.segregation`).
    """

    c: float = DEFAULT_DRAG_RATE
    tau: float = DEFAULT_CORRELATION_TIME
    closure: Closure = "fick"
    scaling: StressScaling = HarmonicScaling()
    segregation: SegregationClosure = DEFAULT_SEGREGATION

    def __post_init__(self) -> None:
        object.__setattr__(self, "c", require_positive("c (drag rate)", self.c))
        object.__setattr__(self, "tau", require_positive("tau (correlation time)", self.tau))
        require_choice("closure", self.closure, CLOSURES)
        if not callable(self.scaling):
            raise TypeError(f"scaling must be callable f(size, harmonic_mean_size), got {self.scaling!r}")
        if not isinstance(self.segregation, SegregationClosure):
            raise TypeError(
                f"segregation must be a segregation closure (e.g. popbal.KineticStressSegregation('higher')), "
                f"got {self.segregation!r}"
            )

    def intruder_fraction(self, size_ratio: float) -> float:
        """f of one intruder of size ``size_ratio · s̄`` in a bed of size s̄ (s̄_H = s̄)."""
        ratio = require_positive("size_ratio", size_ratio)
        fraction = float(self.scaling(ratio, 1.0))
        if not np.isfinite(fraction) or fraction <= 0:
            raise ValueError(f"the stress scaling gave f = {fraction!r} for size ratio {ratio}; f must be > 0")
        return fraction


def segregation_velocity(driver: np.ndarray, fraction: np.ndarray | float, c: float) -> np.ndarray:
    """Segregation velocity of :data:`DEFAULT_SEGREGATION` from its driver (``∇·K`` for the kinetic-stress form), m/s.

    Parameters
    ----------
    driver : ndarray
        The closure's driver G (for the kinetic-stress form ``∇·K``, m/s²), any component.
    fraction : float or ndarray
        Kinetic-stress fraction f (dimensionless), broadcastable.
    c : float
        Drag rate, 1/s.
    """
    return DEFAULT_SEGREGATION.velocity(driver, fraction, c)


def diffusivity(kinetic_pressure: np.ndarray, fraction: np.ndarray | float, tau: float) -> np.ndarray:
    """Isotropic diffusivity ``D = f τ tr K / 2 = f τ p_k``, m²/s."""
    return fraction * tau * kinetic_pressure
