"""Counter-based random numbers: every draw is a pure function of (seed, marker, counter).

A marker's noise therefore does not depend on which thread advances it, on
how the run is split into chunks, or on how many other markers there are:
the first ``N`` markers of a run are exactly a run of ``N`` markers. Each
marker has its own SplitMix64 stream (a state and an odd increment, as in
Java's ``SplittableRandom``), and draw ``k`` of it is the SplitMix64 output
``mix(state + k · increment)``.
"""

from __future__ import annotations

import numba
import numpy as np

from popbal.lagrangian.compiled import helper, parallel_kernel

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MUL1 = np.uint64(0xBF58476D1CE4E5B9)
_MUL2 = np.uint64(0x94D049BB133111EB)
_SHIFT1 = np.uint64(30)
_SHIFT2 = np.uint64(27)
_SHIFT3 = np.uint64(31)
_MANTISSA_SHIFT = np.uint64(11)
_ONE = np.uint64(1)
_TWO_TO_MINUS_53 = 1.0 / 9007199254740992.0
_TWO_PI = 2.0 * np.pi
_POLAR_ATTEMPTS = 3
_DRAWS_PER_PAIR = 8

#: Stream purposes: the noise of the time steps and the initial positions.
NOISE_STREAM = 0
START_STREAM = 1


@helper
def mix64(z: np.uint64) -> np.uint64:  # pragma: no cover - compiled
    """SplitMix64 finaliser: a bijective avalanche of 64-bit integers."""
    z = (z ^ (z >> _SHIFT1)) * _MUL1
    z = (z ^ (z >> _SHIFT2)) * _MUL2
    return z ^ (z >> _SHIFT3)


@helper
def marker_stream(seed: int, marker: int, purpose: int) -> tuple[np.uint64, np.uint64]:  # pragma: no cover
    """State and odd increment of the stream of ``marker`` for ``purpose`` under ``seed``."""
    base = mix64(np.uint64(seed) * _GOLDEN + np.uint64(purpose))
    state = mix64(base + np.uint64(marker) * _GOLDEN)
    increment = mix64(state + _GOLDEN) | _ONE
    return state, increment


@helper
def uniform(state: np.uint64, increment: np.uint64, counter: int) -> float:  # pragma: no cover - compiled
    """Draw ``counter`` of a stream as a uniform number in (0, 1] with 53 random bits."""
    bits = mix64(state + np.uint64(counter) * increment)
    return (float(bits >> _MANTISSA_SHIFT) + 1.0) * _TWO_TO_MINUS_53


@helper
def normal_pair(state: np.uint64, increment: np.uint64, counter: int) -> tuple[float, float]:  # pragma: no cover
    """Two independent standard normal numbers for step ``counter`` of a stream.

    Marsaglia's polar method on draws ``8 counter … 8 counter + 5`` (three tries,
    each accepted with probability π/4); in the rare case (1 %) that all three
    are rejected, Box–Muller on draws ``8 counter + 6, + 7``. Each branch gives an
    exact normal pair from draws independent of the decision to take it, so the
    result is exactly normal.
    """
    base = _DRAWS_PER_PAIR * counter
    for attempt in range(_POLAR_ATTEMPTS):
        a = 2.0 * uniform(state, increment, base + 2 * attempt) - 1.0
        b = 2.0 * uniform(state, increment, base + 2 * attempt + 1) - 1.0
        radius2 = a * a + b * b
        if 0.0 < radius2 < 1.0:
            factor = np.sqrt(-2.0 * np.log(radius2) / radius2)
            return a * factor, b * factor
    radius = np.sqrt(-2.0 * np.log(uniform(state, increment, base + 2 * _POLAR_ATTEMPTS)))
    angle = _TWO_PI * uniform(state, increment, base + 2 * _POLAR_ATTEMPTS + 1)
    return radius * np.cos(angle), radius * np.sin(angle)


@parallel_kernel
def stream_uniforms(seed: int, purpose: int, n_markers: int, n_draws: int) -> np.ndarray:  # pragma: no cover
    """The first ``n_draws`` uniforms of every marker's stream, shape (n_markers, n_draws)."""
    out = np.empty((n_markers, n_draws))
    for m in numba.prange(n_markers):
        state, increment = marker_stream(seed, m, purpose)
        for k in range(n_draws):
            out[m, k] = uniform(state, increment, k)
    return out


@parallel_kernel
def stream_normals(seed: int, n_markers: int, n_pairs: int) -> np.ndarray:  # pragma: no cover
    """The noise pairs that steps ``0 … n_pairs − 1`` of each marker draw, shape (n_markers, n_pairs, 2)."""
    out = np.empty((n_markers, n_pairs, 2))
    for m in numba.prange(n_markers):
        state, increment = marker_stream(seed, m, NOISE_STREAM)
        for k in range(n_pairs):
            out[m, k, 0], out[m, k, 1] = normal_pair(state, increment, k)
    return out
