"""Polydisperse mixtures: volume fractions φ(x, z, s) of N size classes.

Size classes, from explicit sizes, log-normal or uniform distributions or a
measured sieve curve (:mod:`~popbal.mixture.size_classes`) → pairwise-exchange
fluxes for every closure (:mod:`~popbal.mixture.exchange`, compiled face loops in
:mod:`~popbal.mixture.kernels`) → Newton with pseudo-transient continuation
(:mod:`~popbal.mixture.newton`, :mod:`~popbal.mixture.linear`,
:mod:`~popbal.mixture.krylov`, :mod:`~popbal.mixture.steady`), implicit time
stepping (:mod:`~popbal.mixture.transient`), checkpoints and restarts
(:mod:`~popbal.mixture.checkpoint`) and the py-pde equation
(:mod:`~popbal.mixture.pypde`), steady states on adapted grids
(:mod:`~popbal.mixture.adaptive`) → the local size distribution and its d10/d50/d90
(:mod:`~popbal.mixture.distribution`) and outputs (:mod:`~popbal.mixture.outputs`).
Exact zero-flux column states for tests: :mod:`~popbal.mixture.column`.
"""

from popbal.errors import ConvergenceError
from popbal.mixture.adaptive import adaptive_steady_mixture
from popbal.mixture.checkpoint import CheckpointMismatch
from popbal.mixture.distribution import LocalDistribution
from popbal.mixture.exchange import DIFFUSION_OPTIONS, MixtureExchange
from popbal.mixture.newton import NewtonProgress
from popbal.mixture.pypde import MixturePDE
from popbal.mixture.results import MixtureComposition, MixtureEvolution, MixtureState
from popbal.mixture.size_classes import SizeClasses, harmonic_mean_size, mean_size, size_classes
from popbal.mixture.steady import steady_mixture
from popbal.mixture.transient import evolve_mixture

__all__ = [
    "DIFFUSION_OPTIONS",
    "CheckpointMismatch",
    "ConvergenceError",
    "LocalDistribution",
    "MixtureComposition",
    "MixtureEvolution",
    "MixtureExchange",
    "MixturePDE",
    "MixtureState",
    "NewtonProgress",
    "SizeClasses",
    "adaptive_steady_mixture",
    "evolve_mixture",
    "harmonic_mean_size",
    "mean_size",
    "size_classes",
    "steady_mixture",
]
