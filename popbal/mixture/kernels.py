r"""Compiled (numba) face loops of the mixture exchange: common drift, fluxes, Jacobian factors, rate.

Face-by-class arrays are stored face-major, shape (n_faces, N), so that the
sums over classes that every face needs run over contiguous memory; volume
fractions are class-major, shape (N, n_cells), as the per-class linear solves
need them. The face coefficients come from
:func:`popbal.operator.scharfetter_gummel.fitted_face`, the one definition of
the exponentially fitted flux. For ``ito`` the fit is applied to ``D φ``: its
coefficients are the ``fick`` ones of the face diffusivity ``D_f`` scaled by
``D_L/D_f`` and ``D_U/D_f`` (the form of
:func:`popbal.operator.scharfetter_gummel.face_coefficients`).

:func:`exchange_faces` (the Newton path, with derivatives) and
:func:`mixture_rate` (py-pde's explicit path) share :func:`face_drift`.

The Newton path's two face loops (:func:`exchange_faces`, :func:`jacobian_product`)
split their faces into ranges that run side by side on popbal's solver threads
(:func:`popbal.numerics.solver_threads.map_in_threads`; the compiled loops release the GIL)
where a range holds at least :data:`~popbal.numerics.solver_threads.THREADED_UNKNOWNS`
face-class pairs: each face writes its own rows of face-by-class arrays, and one
serial pass (:func:`_gather_faces`) adds them into the cells in face order, so the
result is the same whether the ranges ran side by side or not.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import numba
import numpy as np

from popbal.numerics.solver_threads import THREADED_UNKNOWNS, map_in_threads, solver_threads
from popbal.operator.scharfetter_gummel import fitted_face

R = TypeVar("R")

_EPS = float(np.finfo(float).eps)
#: Largest number of safeguarded Newton iterations for the common drift of a face.
MAX_DRIFT_ITERATIONS = 200
#: Face ranges per solver thread of the Newton path's face loops: more ranges than threads even out faces whose
#: common drift takes more Newton iterations than others'.
RANGES_PER_THREAD = 2


@numba.njit(cache=True)
def face_drift(
    phi_lower: np.ndarray,
    phi_upper: np.ndarray,
    base: np.ndarray,
    diffusivity: np.ndarray,
    scale_lower: np.ndarray,
    scale_upper: np.ndarray,
    spacing: float,
    total: float,
    guess: float,
    coefficients: np.ndarray,
    offset: float,
) -> float:  # pragma: no cover - compiled
    """Root W of ``Σ_k (s_L a_k φ_kL − s_U b_k φ_kU) + offset = total`` on one face, by safeguarded Newton.

    On return ``coefficients`` (4, N) holds :func:`fitted_face`'s ``a, b, ∂a/∂v,
    ∂a/∂D`` of every class at the returned drift.

    ``a_k, b_k`` are the fitted coefficients of drift ``base_k + W`` (m/s) and
    diffusivity ``diffusivity_k`` (m²/s); ``scale_lower/upper`` are 1 (fick) or
    ``D_L/D_f, D_U/D_f`` (ito). The left side increases with W. The bracket
    holds a sign change because, for ``v ≤ 0``, ``s_L a ≤ D_L/h`` and
    ``s_U b ≥ −s_U v``, and symmetrically for ``v ≥ 0``. ``offset`` is a flux that
    does not depend on W (the frozen corrections of :mod:`popbal.mixture.correction`,
    0 without them); it shifts the bracket. Returns NaN if the iteration does not
    converge.
    """
    n = base.size
    rate_lower = 0.0
    rate_upper = 0.0
    weight_lower = 0.0
    weight_upper = 0.0
    base_max = -np.inf
    base_min = np.inf
    for k in range(n):
        rate_lower += scale_lower[k] * diffusivity[k] / spacing * phi_lower[k]
        rate_upper += scale_upper[k] * diffusivity[k] / spacing * phi_upper[k]
        weight_lower += scale_lower[k] * phi_lower[k]
        weight_upper += scale_upper[k] * phi_upper[k]
        base_max = max(base_max, base[k])
        base_min = min(base_min, base[k])
    low = -base_max - max(0.0, (rate_lower + offset - total) / weight_upper)
    high = -base_min + max(0.0, (rate_upper - offset + total) / weight_lower)
    drift = min(max(guess, low), high)
    for _ in range(MAX_DRIFT_ITERATIONS):
        excess = offset - total
        slope = 0.0
        scale = abs(total) + abs(offset)
        for k in range(n):
            a, b, da, d_dD = fitted_face(base[k] + drift, diffusivity[k], spacing)
            coefficients[0, k] = a
            coefficients[1, k] = b
            coefficients[2, k] = da
            coefficients[3, k] = d_dD
            lower = scale_lower[k] * phi_lower[k]
            upper = scale_upper[k] * phi_upper[k]
            excess += a * lower - b * upper
            slope += da * lower - (da - 1.0) * upper
            scale += a * lower + b * upper
        if excess < 0.0:
            low = drift
        elif excess > 0.0:
            high = drift
        if abs(excess) <= 4 * _EPS * scale or high - low <= 4 * _EPS * abs(drift):
            return drift
        proposal = drift - excess / slope if slope > 0.0 else 0.5 * (low + high)
        if not (low < proposal < high):
            proposal = 0.5 * (low + high)
        drift = proposal
    return np.nan


def exchange_faces(
    phi: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    length: np.ndarray,
    spacing: np.ndarray,
    lower_weight: np.ndarray,
    upper_weight: np.ndarray,
    total: np.ndarray,
    velocity: np.ndarray,
    segregation: np.ndarray,
    dsegregation: np.ndarray,
    pressure: np.ndarray,
    fraction: np.ndarray,
    dfraction: np.ndarray,
    tau: float,
    class_diffusion: bool,
    ito: bool,
    cell_diffusivity: np.ndarray,
    cell_ddiffusivity: np.ndarray,
    extra_lower: np.ndarray,
    extra_upper: np.ndarray,
    guess: np.ndarray,
    drift: np.ndarray,
    a_out: np.ndarray,
    b_out: np.ndarray,
    flux_drift: np.ndarray,
    mu_lower: np.ndarray,
    mu_upper: np.ndarray,
    balance: np.ndarray,
    residual: np.ndarray,
    gross: np.ndarray,
) -> int:
    """Fluxes and Jacobian factors of the state ``phi`` (N, n_cells) on every face.

    Inputs per face: the bulk velocity ū and the kinetic pressure p (n_faces,),
    and per face and class (n_faces, N) the segregation velocity ``û_k`` and its
    derivative ``∂û_k/∂μ_f`` (:class:`popbal.mixture.segregation.FaceSegregation`),
    the stress fraction ``f_k`` and ``∂f_k/∂μ_f``; the drift of class k is
    ``ū + û_k`` (plus the common W) and its diffusivity ``τ p f_k`` (class diffusion)
    or ``τ p``. For ``ito`` also the cell diffusivities (N, n_cells) and their
    derivatives with respect to the cell's μ. ``extra_lower``/``extra_upper`` (n_faces, N,
    m/s, ≥ 0; shape (0, 0) for none) are frozen coefficients added to every class's
    ``a, b`` (the capped correction of :mod:`popbal.mixture.correction`): they do not
    depend on φ or W, so they shift the face balance and enter the Jacobian only
    through ``a, b``. Writes the common drift W (n_faces,), the
    coefficients ``a, b`` (m/s), ``e = ∂flux/∂W``, the derivatives of the flux
    with respect to μ of the lower and upper cell (face interpolation included),
    their sums over the classes ``G_L, G_U, G_W`` (``balance``, (3, n_faces)),
    the residual (N, n_cells, m²/s, zeroed here) and the gross exchange (N,).
    Returns the number of faces whose drift did not converge (they exchange nothing).
    """
    n_faces, n = lower.size, phi.shape[0]
    flows = np.empty((n_faces, n))
    gross_faces = np.empty((n_faces, n))
    inputs = (
        phi, lower, upper, length, spacing, lower_weight, upper_weight, total, velocity, segregation, dsegregation,
        pressure, fraction, dfraction, tau, class_diffusion, ito, cell_diffusivity, cell_ddiffusivity, extra_lower,
        extra_upper, guess,
    )  # fmt: skip
    outputs = (drift, a_out, b_out, flux_drift, mu_lower, mu_upper, balance, flows, gross_faces)
    failed = sum(on_face_ranges(lambda first, last: _exchange_block(first, last, inputs, outputs), n_faces, n))
    _gather_faces(flows, lower, upper, residual)
    _sum_faces(gross_faces, gross)
    return failed


def on_face_ranges(loop: Callable[[int, int], R], n_faces: int, n_classes: int) -> list[R]:
    """``loop(first, last)`` over consecutive ranges of the ``n_faces`` faces, side by side where they are large.

    The faces form :data:`RANGES_PER_THREAD` ranges per solver thread where each range then holds at least
    :data:`~popbal.numerics.solver_threads.THREADED_UNKNOWNS` face-class pairs (the ranges run on
    :func:`~popbal.numerics.solver_threads.map_in_threads`), else one range on the calling thread.
    ``loop`` must release the GIL and write only its own faces' outputs.

    Examples
    --------
    >>> on_face_ranges(lambda first, last: (first, last), 10, 1)
    [(0, 10)]
    """
    threads = solver_threads()
    count = RANGES_PER_THREAD * threads
    if threads == 1 or n_faces * n_classes < count * THREADED_UNKNOWNS:
        count = 1
    bounds = [n_faces * i // count for i in range(count + 1)]
    return map_in_threads(lambda span: loop(*span), list(zip(bounds[:-1], bounds[1:])))


@numba.njit(cache=True, nogil=True)
def _exchange_block(first: int, last: int, inputs: tuple, outputs: tuple) -> int:  # pragma: no cover - compiled
    """:func:`exchange_faces` on faces ``first`` to ``last − 1``: each face's outputs, its flows and gross
    exchange per class (``outputs[-2:]``, (n_faces, N), m²/s) in place of the cell sums; the faces that failed."""
    phi, lower, upper, length, spacing, lower_weight, upper_weight, total, velocity, segregation = inputs[:10]
    dsegregation, pressure, fraction, dfraction, tau, class_diffusion, ito, cell_diffusivity = inputs[10:18]
    cell_ddiffusivity, extra_lower, extra_upper, guess = inputs[18:]
    drift, a_out, b_out, flux_drift, mu_lower, mu_upper, balance, flows, gross_faces = outputs
    n = phi.shape[0]
    phi_lower = np.empty(n)
    phi_upper = np.empty(n)
    scale_lower = np.ones(n)
    scale_upper = np.ones(n)
    base = np.empty(n)
    diffusivity = np.empty(n)
    coefficients = np.empty((4, n))
    failed = 0
    corrected = extra_lower.shape[0] > 0
    for f in range(first, last):
        lo = lower[f]
        up = upper[f]
        h = spacing[f]
        bulk = tau * pressure[f]
        offset = 0.0
        if corrected:
            for k in range(n):
                offset += extra_lower[f, k] * phi[k, lo] - extra_upper[f, k] * phi[k, up]
        for k in range(n):
            phi_lower[k] = phi[k, lo]
            phi_upper[k] = phi[k, up]
            base[k] = velocity[f] + segregation[f, k]
            diffusivity[k] = bulk * fraction[f, k] if class_diffusion else bulk
            if ito and diffusivity[k] > 0.0:
                scale_lower[k] = cell_diffusivity[k, lo] / diffusivity[k]
                scale_upper[k] = cell_diffusivity[k, up] / diffusivity[k]
            else:
                scale_lower[k] = 1.0
                scale_upper[k] = 1.0
        w = face_drift(phi_lower, phi_upper, base, diffusivity, scale_lower, scale_upper, h, total[f], guess[f], coefficients, offset)
        if np.isnan(w):
            failed += 1
            flows[f, :] = 0.0
            gross_faces[f, :] = 0.0
            continue
        drift[f] = w
        balance[0, f] = 0.0
        balance[1, f] = 0.0
        balance[2, f] = 0.0
        for k in range(n):
            d = diffusivity[k]
            dbase = dsegregation[f, k]
            ddiffusivity = bulk * dfraction[f, k] if class_diffusion else 0.0
            a, b, da, d_dD = coefficients[0, k], coefficients[1, k], coefficients[2, k], coefficients[3, k]
            sl = scale_lower[k]
            su = scale_upper[k]
            pl = phi_lower[k]
            pu = phi_upper[k]
            e = sl * da * pl - su * (da - 1.0) * pu
            if ito and d > 0.0:
                m_face = e * dbase + (sl * (d_dD - a / d) * pl - su * (d_dD - b / d) * pu) * ddiffusivity
                m_lower = cell_ddiffusivity[k, lo] * a * pl / d
                m_upper = -cell_ddiffusivity[k, up] * b * pu / d
            else:
                m_face = e * dbase + d_dD * (pl - pu) * ddiffusivity
                m_lower = 0.0
                m_upper = 0.0
            a *= sl
            b *= su
            if corrected:
                a += extra_lower[f, k]
                b += extra_upper[f, k]
            flows[f, k] = length[f] * (a * pl - b * pu)
            gross_faces[f, k] = length[f] * (a * pl + b * pu)
            a_out[f, k] = a
            b_out[f, k] = b
            flux_drift[f, k] = e
            mu_lower[f, k] = m_lower + lower_weight[f] * m_face
            mu_upper[f, k] = m_upper + upper_weight[f] * m_face
            balance[0, f] += mu_lower[f, k]
            balance[1, f] += mu_upper[f, k]
            balance[2, f] += e
    return failed


@numba.njit(cache=True)
def _gather_faces(flows: np.ndarray, lower: np.ndarray, upper: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """``out`` (N, n_cells): the face flows (n_faces, N) out of each cell minus those into it, added in face order."""
    out[:] = 0.0
    for f in range(lower.size):
        lo = lower[f]
        up = upper[f]
        for k in range(flows.shape[1]):
            out[k, lo] += flows[f, k]
            out[k, up] -= flows[f, k]


@numba.njit(cache=True)
def _sum_faces(per_face: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """``out`` (N,): the sums of ``per_face`` (n_faces, N) over the faces, in face order."""
    out[:] = 0.0
    for f in range(per_face.shape[0]):
        for k in range(per_face.shape[1]):
            out[k] += per_face[f, k]


def jacobian_product(
    x: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    length: np.ndarray,
    inverse_sizes: np.ndarray,
    total_lower: np.ndarray,
    total_upper: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    flux_drift: np.ndarray,
    mu_lower: np.ndarray,
    mu_upper: np.ndarray,
    balance: np.ndarray,
    out: np.ndarray,
) -> None:
    r"""``out = (∂ residual/∂φ) x`` for x and out of shape (N, n_cells).

    On each face, with ``δμ_L = Σ_r x_{rL}/s_r`` (and U),
    ``δW = −(Σ_r [(a_r − p̄) x_{rL} + (q̄ − b_r) x_{rU}] + G_L δμ_L + G_U δμ_U) / G_W``
    (the implicit function theorem on the face balance, ``G = Σ_k`` of the factors)
    and ``δflux_k = a_k x_{kL} − b_k x_{kU} + m_{kL} δμ_L + m_{kU} δμ_U + e_k δW``.
    """
    flows = np.empty((lower.size, x.shape[0]))
    inputs = (x, lower, upper, length, inverse_sizes, total_lower, total_upper, a, b, flux_drift, mu_lower, mu_upper, balance)
    on_face_ranges(lambda first, last: _jacobian_block(first, last, inputs, flows), lower.size, x.shape[0])
    _gather_faces(flows, lower, upper, out)


@numba.njit(cache=True, nogil=True)
def _jacobian_block(first: int, last: int, inputs: tuple, flows: np.ndarray) -> None:  # pragma: no cover - compiled
    """:func:`jacobian_product`'s face flows ``length × δflux`` (n_faces, N, m²/s) of faces ``first`` to ``last − 1``."""
    x, lower, upper, length, inverse_sizes, total_lower, total_upper, a, b, flux_drift, mu_lower, mu_upper, balance = inputs
    n = x.shape[0]
    for f in range(first, last):
        lo = lower[f]
        up = upper[f]
        dmu_lower = 0.0
        dmu_upper = 0.0
        excess = 0.0
        for k in range(n):
            xl = x[k, lo]
            xu = x[k, up]
            dmu_lower += inverse_sizes[k] * xl
            dmu_upper += inverse_sizes[k] * xu
            excess += (a[f, k] - total_lower[f]) * xl + (total_upper[f] - b[f, k]) * xu
        ddrift = -(excess + balance[0, f] * dmu_lower + balance[1, f] * dmu_upper) / balance[2, f]
        for k in range(n):
            dflux = (
                a[f, k] * x[k, lo]
                - b[f, k] * x[k, up]
                + mu_lower[f, k] * dmu_lower
                + mu_upper[f, k] * dmu_upper
                + flux_drift[f, k] * ddrift
            )
            flows[f, k] = length[f] * dflux


@numba.njit(cache=True)
def mixture_rate(
    phi: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    length: np.ndarray,
    spacing: np.ndarray,
    velocity: np.ndarray,
    driver: np.ndarray,
    pressure: np.ndarray,
    cell_pressure: np.ndarray,
    lower_weight: np.ndarray,
    upper_weight: np.ndarray,
    total_lower: np.ndarray,
    total_upper: np.ndarray,
    area: np.ndarray,
    inverse_sizes: np.ndarray,
    coefficient: float,
    exponent: float,
    tau: float,
    class_diffusion: bool,
    ito: bool,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Write ``∂φ/∂t`` (1/s) of the flat fractions ``phi`` (N, nx·nz) into ``out`` (same shape).

    The scaling is the power law ``f = (s̄_H/s)^α`` (α = ``exponent``, 1 for the
    paper's) and the segregation velocity ``β (1 − f) G`` (β = ``coefficient``,
    G = ``driver``). Face arrays are indexed by open face, ``lower``/``upper``
    are flat grid indices, ``area`` the flat cell areas (m²) and
    ``cell_pressure`` the flat kinetic pressure (m²/s²). Raises if the common
    drift of a face does not converge.
    """
    n = phi.shape[0]
    base = np.empty(n)
    diff = np.empty(n)
    phi_lower = np.empty(n)
    phi_upper = np.empty(n)
    scale_lower = np.ones(n)
    scale_upper = np.ones(n)
    coefficients = np.empty((4, n))
    out[:] = 0.0
    for f in range(lower.size):
        lo = lower[f]
        up = upper[f]
        h = spacing[f]
        mu_lo = 0.0
        mu_up = 0.0
        s_lower = 0.0
        s_upper = 0.0
        for k in range(n):
            phi_lower[k] = phi[k, lo]
            phi_upper[k] = phi[k, up]
            mu_lo += inverse_sizes[k] * phi_lower[k]
            mu_up += inverse_sizes[k] * phi_upper[k]
            s_lower += phi_lower[k]
            s_upper += phi_upper[k]
        mu = lower_weight[f] * mu_lo + upper_weight[f] * mu_up
        total = total_lower[f] * s_lower - total_upper[f] * s_upper
        for k in range(n):
            fraction = (inverse_sizes[k] / mu) ** exponent
            base[k] = velocity[f] + coefficient * (1.0 - fraction) * driver[f]
            own = fraction if class_diffusion else 1.0
            diff[k] = tau * pressure[f] * own
            if ito and diff[k] > 0.0:
                own_lower = (inverse_sizes[k] / mu_lo) ** exponent if class_diffusion else 1.0
                own_upper = (inverse_sizes[k] / mu_up) ** exponent if class_diffusion else 1.0
                scale_lower[k] = tau * cell_pressure[lo] * own_lower / diff[k]
                scale_upper[k] = tau * cell_pressure[up] * own_upper / diff[k]
            else:
                scale_lower[k] = 1.0
                scale_upper[k] = 1.0
        drift = face_drift(phi_lower, phi_upper, base, diff, scale_lower, scale_upper, h, total, 0.0, coefficients, 0.0)
        if np.isnan(drift):
            raise FloatingPointError("the common drift of a face did not converge")
        for k in range(n):
            a, b = coefficients[0, k], coefficients[1, k]
            flow = length[f] * (scale_lower[k] * a * phi_lower[k] - scale_upper[k] * b * phi_upper[k])
            out[k, lo] -= flow / area[lo]
            out[k, up] += flow / area[up]
