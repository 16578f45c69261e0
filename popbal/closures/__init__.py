"""Closures of the segregation theory: stress scalings, segregation velocities, diffusivity (MODEL.md §§2–3)."""

from popbal.closures.parameters import (
    CLOSURES,
    DEFAULT_CORRELATION_TIME,
    DEFAULT_DRAG_RATE,
    DEFAULT_SEGREGATION,
    Closure,
    SegregationParameters,
    diffusivity,
    segregation_velocity,
)
from popbal.closures.scaling import HarmonicScaling, PowerLawScaling, StressScaling
from popbal.closures.segregation import (
    DIRECTIONS,
    SEGREGATION_CLOSURES,
    DensityWeightedSegregation,
    Direction,
    KineticStressSegregation,
    PressureGravitySegregation,
    SegregationClosure,
    SegregationName,
    ShearGravitySegregation,
    segregation_closure,
)

__all__ = [
    "CLOSURES",
    "DEFAULT_CORRELATION_TIME",
    "DEFAULT_DRAG_RATE",
    "DEFAULT_SEGREGATION",
    "DIRECTIONS",
    "SEGREGATION_CLOSURES",
    "Closure",
    "DensityWeightedSegregation",
    "Direction",
    "HarmonicScaling",
    "KineticStressSegregation",
    "PowerLawScaling",
    "PressureGravitySegregation",
    "SegregationClosure",
    "SegregationName",
    "SegregationParameters",
    "ShearGravitySegregation",
    "StressScaling",
    "diffusivity",
    "segregation_closure",
    "segregation_velocity",
]
