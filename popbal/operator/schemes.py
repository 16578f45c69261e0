r"""Face-flux schemes of the advection–diffusion operator, one class per scheme.

Every scheme gives, on each open face between a lower cell L and an upper cell
U, the two coefficients of the face flux per unit face length

.. math::
    F = a\,P_L - b\,P_U \qquad (\text{m/s each}),

from the normal drift ``v``, the diffusivities and the face geometry. Solvers
turn ``(a, b)`` into transfer rates (:class:`popbal.operator.TransferRates`), so a
scheme is the one place where a face flux is defined, whichever solver uses it.

- :class:`ExponentialFitting` (Scharfetter–Gummel): ``a, b ≥ 0`` for every input,
  so its generator is an M-matrix; exact for 1D steady states, first order at high
  cell Péclet number.
- :class:`CentralDifferencing`: linear interpolation of the advected density and a
  two-point diffusive flux; second order, but ``b < 0`` where the cell Péclet number
  exceeds 2, so on its own it does not keep densities non-negative.
  :func:`popbal.solvers.corrected.corrected_stationary_distribution` combines the two.

The classes hold no state and work on arrays of any dimension, so a 3D grid
needs only its own face geometry.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from popbal.checks import require_choice
from popbal.closures import CLOSURES
from popbal.operator.scharfetter_gummel import face_coefficients


@dataclass(frozen=True)
class FaceData:
    """Everything a scheme needs on each open face (1D arrays, one entry per face).

    Attributes
    ----------
    drift : ndarray
        Intruder drift normal to the face, positive from L to U, m/s.
    face_diffusivity : ndarray
        Diffusivity interpolated to the face, m²/s.
    lower_diffusivity, upper_diffusivity : ndarray
        Diffusivity in the cells either side, m²/s.
    spacing : ndarray
        Distance between the two cell centres, m.
    lower_weight : ndarray
        Weight of the lower cell in the linear interpolation to the face (dimensionless).
    """

    drift: np.ndarray
    face_diffusivity: np.ndarray
    lower_diffusivity: np.ndarray
    upper_diffusivity: np.ndarray
    spacing: np.ndarray
    lower_weight: np.ndarray


class FaceScheme(ABC):
    """A face-flux scheme: coefficients ``(a, b)`` of ``F = a P_L − b P_U``."""

    #: Name used in run records and error messages.
    name: ClassVar[str]
    #: Whether ``a, b ≥ 0`` for every input (the generator is then an M-matrix).
    positive: ClassVar[bool]

    def coefficients(self, faces: FaceData, closure: str = "fick") -> tuple[np.ndarray, np.ndarray]:
        """Flux coefficients ``(a, b)``, m/s each, for ``closure`` ∈ {"fick", "ito"}."""
        require_choice("closure", closure, CLOSURES)
        return self._coefficients(faces, closure)

    @abstractmethod
    def _coefficients(self, faces: FaceData, closure: str) -> tuple[np.ndarray, np.ndarray]: ...

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class ExponentialFitting(FaceScheme):
    """Scharfetter–Gummel exponential fitting (see :mod:`popbal.operator.scharfetter_gummel`)."""

    name = "exponential_fitting"
    positive = True

    def _coefficients(self, faces: FaceData, closure: str) -> tuple[np.ndarray, np.ndarray]:
        return face_coefficients(
            faces.drift,
            faces.face_diffusivity,
            faces.lower_diffusivity,
            faces.upper_diffusivity,
            faces.spacing,
            closure,
        )


class CentralDifferencing(FaceScheme):
    r"""Second-order central fluxes.

    ``fick``: :math:`F = v\,(w P_L + (1-w) P_U) - D_f (P_U - P_L)/h`;
    ``ito``: :math:`F = v\,(w P_L + (1-w) P_U) - (D_U P_U - D_L P_L)/h`, with ``w``
    the lower cell's interpolation weight. A uniform density carries exactly the
    flux ``v P``, as with exponential fitting, so the well-mixed condition holds.
    """

    name = "central"
    positive = False

    def _coefficients(self, faces: FaceData, closure: str) -> tuple[np.ndarray, np.ndarray]:
        w = faces.lower_weight
        if closure == "fick":
            lower_d = upper_d = faces.face_diffusivity
        else:
            lower_d, upper_d = faces.lower_diffusivity, faces.upper_diffusivity
        a = w * faces.drift + lower_d / faces.spacing
        b = -(1.0 - w) * faces.drift + upper_d / faces.spacing
        return a, b


#: The schemes by name.
SCHEMES: dict[str, FaceScheme] = {scheme.name: scheme for scheme in (ExponentialFitting(), CentralDifferencing())}
