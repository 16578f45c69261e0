"""Counter-based random numbers: every draw is a pure function of (seed, marker, counter).

A marker's noise therefore does not depend on which thread advances it, on
how the run is split into chunks, or on how many other markers there are:
the first ``N`` markers of a run are exactly a run of ``N`` markers. Each
marker has its own SplitMix64 stream (a state and an odd increment, as in
Java's ``SplittableRandom``), and draw ``k`` of it is the SplitMix64 output
``mix(state + k · increment)``.

Normal numbers come from Marsaglia and Tsang's ziggurat (128 layers, in
Doornik's ``ZIGNOR`` form): one draw per number in 98.8 % of cases, without a
logarithm or a square root, which made the marker kernel about 15 % faster
than Marsaglia's polar method.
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
_LAYER_BITS = np.uint64(127)

#: Draws reserved for each normal number, and for each step of a marker (two numbers).
_DRAWS_PER_NORMAL = 8
_DRAWS_PER_PAIR = 2 * _DRAWS_PER_NORMAL
#: Of a normal's draws, those the ziggurat may use; the last two are the fallback's.
_ZIGGURAT_DRAWS = _DRAWS_PER_NORMAL - 2

#: Ziggurat of the standard normal density ``f(x) = exp(−x²/2)`` with 128 layers of area ``V``
#: and base strip edge ``R`` (Marsaglia & Tsang 2000).
_ZIGGURAT_LAYERS = 128
_ZIGGURAT_R = 3.442619855899
_ZIGGURAT_V = 9.91256303526217e-3


def _ziggurat_edges() -> tuple[np.ndarray, np.ndarray]:
    """Layer edges ``x_0 > x_1 = R > … > x_128 = 0`` and the ratios ``x_{i+1} / x_i`` (the rectangle tests)."""
    edges = np.empty(_ZIGGURAT_LAYERS + 1)
    edges[0] = _ZIGGURAT_V / np.exp(-0.5 * _ZIGGURAT_R**2)
    edges[1] = _ZIGGURAT_R
    for i in range(2, _ZIGGURAT_LAYERS):
        edges[i] = np.sqrt(-2.0 * np.log(_ZIGGURAT_V / edges[i - 1] + np.exp(-0.5 * edges[i - 1] ** 2)))
    edges[_ZIGGURAT_LAYERS] = 0.0
    return edges, edges[1:] / edges[:-1]


_ZIGGURAT_X, _ZIGGURAT_RATIO = _ziggurat_edges()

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
def _unit(bits: np.uint64) -> float:  # pragma: no cover - compiled
    """The top 53 bits of a draw as a uniform number in (0, 1]."""
    return (float(bits >> _MANTISSA_SHIFT) + 1.0) * _TWO_TO_MINUS_53


@helper
def _draw(state: np.uint64, increment: np.uint64, counter: int) -> np.uint64:  # pragma: no cover - compiled
    return mix64(state + np.uint64(counter) * increment)


@helper
def uniform(state: np.uint64, increment: np.uint64, counter: int) -> float:  # pragma: no cover - compiled
    """Draw ``counter`` of a stream as a uniform number in (0, 1] with 53 random bits."""
    return _unit(_draw(state, increment, counter))


@helper
def normal(state: np.uint64, increment: np.uint64, first: int) -> float:  # pragma: no cover - compiled
    """A standard normal number from draws ``first … first + 7`` of a stream.

    The ziggurat may use draws ``first … first + 5``: each try takes one draw
    (layer from its low 7 bits, abscissa from its top 53 bits), a wedge test one
    more, a tail try two more. In the rare case that these are used up without
    an accepted number (three failed tries: probability 0.0122³ ≈ 2e-6), Box–Muller on draws
    ``first + 6, + 7`` gives it. Every branch returns an exact normal number
    from draws independent of the decision to take it, so the result is
    exactly normal.
    """
    counter = first
    end = first + _ZIGGURAT_DRAWS
    while counter < end:
        bits = _draw(state, increment, counter)
        counter += 1
        layer = int(bits & _LAYER_BITS)
        u = 2.0 * _unit(bits) - 1.0
        if abs(u) < _ZIGGURAT_RATIO[layer]:
            return u * _ZIGGURAT_X[layer]  # inside the layer's rectangle: 98.8 % of tries
        if layer == 0:
            while counter + 1 < end:  # the tail beyond R, by Marsaglia's exponential rejection
                beyond = -np.log(_unit(_draw(state, increment, counter))) / _ZIGGURAT_R
                height = -np.log(_unit(_draw(state, increment, counter + 1)))
                counter += 2
                if 2.0 * height >= beyond * beyond:
                    return _ZIGGURAT_R + beyond if u > 0.0 else -(_ZIGGURAT_R + beyond)
            break
        if counter >= end:
            break
        x = u * _ZIGGURAT_X[layer]
        lower = np.exp(-0.5 * (_ZIGGURAT_X[layer] ** 2 - x * x))
        upper = np.exp(-0.5 * (_ZIGGURAT_X[layer + 1] ** 2 - x * x))
        height = _unit(_draw(state, increment, counter))
        counter += 1
        if upper + height * (lower - upper) < 1.0:
            return x  # under the density in the layer's wedge
    radius = np.sqrt(-2.0 * np.log(_unit(_draw(state, increment, first + _ZIGGURAT_DRAWS))))
    return radius * np.cos(_TWO_PI * _unit(_draw(state, increment, first + _ZIGGURAT_DRAWS + 1)))


@helper
def normal_pair(state: np.uint64, increment: np.uint64, counter: int) -> tuple[float, float]:  # pragma: no cover
    """Two independent standard normal numbers for step ``counter`` of a stream (draws ``16 counter …``)."""
    base = _DRAWS_PER_PAIR * counter
    return normal(state, increment, base), normal(state, increment, base + _DRAWS_PER_NORMAL)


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
