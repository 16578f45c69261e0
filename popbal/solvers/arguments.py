"""Normalisation of the arguments shared by the intruder solvers."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from popbal.checks import require_positive
from popbal.closures import DEFAULT_SEGREGATION, HarmonicScaling, SegregationClosure, SegregationParameters, StressScaling
from popbal.fields.kinematic import KinematicField


def size_ratio_array(size_ratio: float | Sequence[float] | np.ndarray) -> tuple[np.ndarray, bool]:
    """Validated size ratios as an array, and whether a single number was given."""
    scalar = np.ndim(size_ratio) == 0
    values = np.atleast_1d(np.asarray(size_ratio, dtype=object))
    if values.ndim != 1 or values.size == 0:
        raise ValueError(f"size_ratio must be a number or a non-empty 1D sequence, got {size_ratio!r}")
    return np.array([require_positive("size_ratio", v) for v in values]), scalar


def segregation_parameters(
    c: float,
    tau: float,
    closure: str,
    scaling: StressScaling | None,
    segregation: SegregationClosure | None = None,
) -> SegregationParameters:
    """Validated parameters (c > 0, τ > 0, known closure, callable scaling, segregation closure)."""
    return SegregationParameters(
        c=c,
        tau=tau,
        closure=closure,  # type: ignore[arg-type]
        scaling=scaling or HarmonicScaling(),
        segregation=DEFAULT_SEGREGATION if segregation is None else segregation,
    )


def require_field(field: KinematicField) -> KinematicField:
    """Raise unless ``field`` is a KinematicField on a connected bed."""
    if not isinstance(field, KinematicField):
        raise TypeError(f"field must be a popbal.KinematicField, got {type(field).__name__}")
    field.grid.require_connected()
    return field
