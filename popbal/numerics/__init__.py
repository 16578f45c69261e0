"""Numerics that know nothing of intruders or mixtures: stationary vectors of generators, sparse LU
and Krylov backends, the capped-correction fixed point, Anderson mixing, Richardson error estimates,
the design of adapted grids and their cell and memory budget (:mod:`popbal.numerics.grid_design`) and
the refresh policy of a lagged correction in time stepping."""

from popbal.numerics.accuracy import DensityMoments, ErrorEstimate, richardson_estimate
from popbal.numerics.refresh import CORRECTION_REFRESH, CORRECTION_REFRESH_STEPS, SETTLED, correction_is_stale
from popbal.numerics.stationary import IllConditionedSteadyState, stationary_distribution

__all__ = [
    "CORRECTION_REFRESH",
    "CORRECTION_REFRESH_STEPS",
    "SETTLED",
    "DensityMoments",
    "ErrorEstimate",
    "IllConditionedSteadyState",
    "correction_is_stale",
    "richardson_estimate",
    "stationary_distribution",
]
