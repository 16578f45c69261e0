"""Polydisperse mixtures: volume fractions φ(x, z, s) of N size classes (MODEL.md §4).

Size classes (:mod:`~popbal.mixture.size_classes`) → pairwise-exchange fluxes
(:mod:`~popbal.mixture.exchange`) → Newton with pseudo-transient continuation
(:mod:`~popbal.mixture.newton`, :mod:`~popbal.mixture.steady`), implicit time
stepping (:mod:`~popbal.mixture.transient`) and the py-pde equation
(:mod:`~popbal.mixture.pypde`) → outputs (:mod:`~popbal.mixture.outputs`).
"""

from popbal.mixture.exchange import DIFFUSION_OPTIONS, MixtureExchange
from popbal.mixture.newton import ConvergenceError
from popbal.mixture.pypde import MixturePDE
from popbal.mixture.results import MixtureComposition, MixtureEvolution, MixtureParameters, MixtureState
from popbal.mixture.size_classes import SizeClasses, harmonic_mean_size, mean_size, size_classes
from popbal.mixture.steady import steady_mixture
from popbal.mixture.transient import evolve_mixture

__all__ = [
    "DIFFUSION_OPTIONS",
    "ConvergenceError",
    "MixtureComposition",
    "MixtureEvolution",
    "MixtureExchange",
    "MixturePDE",
    "MixtureParameters",
    "MixtureState",
    "SizeClasses",
    "evolve_mixture",
    "harmonic_mean_size",
    "mean_size",
    "size_classes",
    "steady_mixture",
]
