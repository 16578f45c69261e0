r"""Pairwise-exchange face fluxes of a polydisperse mixture, its residual and analytic Jacobian.

MODEL.md §4 writes the segregation and diffusion fluxes of class k as sums of
antisymmetric pair exchanges,

.. math::
    F_k + J_k = \sum_r \Bigl[\phi_k \phi_r (\hat u_k - \hat u_r)
        - \phi_r D_k \nabla\phi_k + \phi_k D_r \nabla\phi_r\Bigr]
    = \phi_k (\hat u_k + W) - D_k \nabla \phi_k,
    \qquad W = \sum_r D_r \nabla\phi_r,

using ``Σ_r φ_r = 1`` and ``Σ_r φ_r û_r = 0``: each class drifts with the bulk, its
own segregation velocity and a drift ``W`` common to all classes (the sum of the
pairs' back-exchanges), and diffuses with its own ``D_k``. Because the pairs
cancel, ``Σ_k (F_k + J_k) = 0``.

Discretely, the face flux of every class is exponentially fitted with its own
drift ``v_k = ū + û_k + W`` and ``D_k`` (so a class of vanishing inventory obeys
exactly the intruder discretisation), and the common drift ``W`` of each face is
the root of the pair-cancellation condition

.. math::
    \sum_k (a_k \phi_{k,L} - b_k \phi_{k,U}) = \bar p\, S_L - \bar q\, S_U,
    \qquad S = \sum_k \phi_k,

whose right-hand side is the bulk volume flux (``= ū`` where ``S = 1``). The left
side increases monotonically with W, so the root is unique. The flux of class k
is ``a_k φ_{k,L} − b_k φ_{k,U}`` with ``a_k, b_k ≥ 0`` (non-negative solutions), it is
in conservation form (exact class inventories), and the classes add up to the
bulk flux on every face (``Σ_k φ_k = 1`` is kept).

Why not a common upwinded bulk flux plus non-negative pair swaps ``α_kr φ_{k,L} φ_{r,U}``:
the flux of a vanishing class is then ``(p + α) φ_L − (q + β) φ_U`` with
``p − q = ū``, ``p, q, α, β ≥ 0``, so its lower coefficient is at least ``ū⁺``;
the intruder's exponentially fitted coefficient ``a(ū + û, D)`` is smaller
than that wherever ``û < 0 < ū`` at high cell Péclet number (most of the default
cell), so such a scheme cannot have the intruder equation as its limit.

Face values: ``s̄_H = 1/μ`` with ``μ = Σ_r φ_r/s_r`` linearly interpolated to the
face, ``f_k = s̄_H/s_k``, ``û_k = −(1 − f_k)(∇·K)/c`` and ``D_k = f_k τ p_k`` (class
diffusion) or ``τ p_k`` for every class (common diffusion).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from popbal.mixture.geometry import MixtureGeometry
from popbal.operator.scharfetter_gummel import FittedCoefficients, fitted_coefficients

#: ``class``: D_k = f_k τ p_k (MODEL.md §4); ``common``: D = τ p_k for every class.
Diffusion = Literal["class", "common"]
DIFFUSION_OPTIONS: tuple[str, ...] = get_args(Diffusion)

#: Largest number of safeguarded Newton iterations for the common drift of a face.
MAX_DRIFT_ITERATIONS = 200


@dataclass(frozen=True, eq=False)
class ExchangeState:
    """Face fluxes of one mixture state, with the factors of the analytic Jacobian.

    With ``x_L, x_U`` the perturbations of the (N, n_faces) face values, the flux
    perturbation is ``a x_L − b x_U + m δμ + e δW`` with
    ``δμ = Σ_r (λ_L x_{r,L} + λ_U x_{r,U})/s_r`` and
    ``δW = −(Σ_r (c_L x_{r,L} + c_U x_{r,U}) + G_μ δμ)/G_W`` (implicit function theorem
    on the face balance).

    Attributes
    ----------
    phi : ndarray, shape (N, n_cells)
        Volume fractions.
    drift : ndarray, shape (n_faces,)
        Common drift W, m/s.
    coefficients : FittedCoefficients
        ``a``, ``b`` and derivatives, each (N, n_faces).
    flux : ndarray, shape (N, n_faces)
        ``a φ_L − b φ_U``, m/s, positive from lower to upper cell.
    residual : ndarray, shape (N, n_cells)
        Net outflow ``Σ_faces ± length · flux``, m²/s (``∂φ/∂t = −residual / V``).
    gross : ndarray, shape (N,)
        ``Σ_faces length · (a φ_L + b φ_U)`` per class, m²/s: the exchange that the residual is measured against.
    flux_mu, flux_drift : ndarray, shape (N, n_faces)
        ``m = ∂flux/∂μ`` (m²/s) and ``e = ∂flux/∂W`` (dimensionless).
    balance_lower, balance_upper : ndarray, shape (N, n_faces)
        ``c_L = a − p̄`` and ``c_U = q̄ − b``, m/s: derivatives of the face balance.
    balance_mu, balance_drift : ndarray, shape (n_faces,)
        ``G_μ = Σ_k m_k`` and ``G_W = Σ_k e_k > 0``.
    """

    phi: np.ndarray
    drift: np.ndarray
    coefficients: FittedCoefficients
    flux: np.ndarray
    residual: np.ndarray
    gross: np.ndarray
    flux_mu: np.ndarray
    flux_drift: np.ndarray
    balance_lower: np.ndarray
    balance_upper: np.ndarray
    balance_mu: np.ndarray
    balance_drift: np.ndarray


class MixtureExchange:
    """The pairwise-exchange discretisation of a mixture on one kinematic field.

    Parameters
    ----------
    geometry : MixtureGeometry
    sizes : ndarray, shape (N,)
        Class sizes s_k (any unit; only ratios matter).
    c : float
        Drag rate, 1/s.
    tau : float
        Correlation time, s.
    diffusion : {"class", "common"}
        Class diffusivities ``f_k τ p_k`` or one diffusivity ``τ p_k``.
    """

    def __init__(
        self, geometry: MixtureGeometry, sizes: np.ndarray, c: float, tau: float, diffusion: Diffusion
    ) -> None:
        self.geometry = geometry
        self.inverse_sizes = 1.0 / np.asarray(sizes, dtype=float)
        self.c = float(c)
        self.tau = float(tau)
        self.diffusion = diffusion
        self.total_lower, self.total_upper = geometry.volume_flux_weights(self.tau)

    @property
    def n_classes(self) -> int:
        """Number of size classes N."""
        return int(self.inverse_sizes.size)

    def face_moment(self, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """``μ = Σ_r φ_r / s_r`` interpolated to each face from (N, n_faces) face values."""
        g = self.geometry
        return g.lower_weight * (self.inverse_sizes @ lower) + g.upper_weight * (self.inverse_sizes @ upper)

    def _drift_and_diffusivity(self, mu: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``ū + û_k`` and ``D_k`` (each (N, n_faces)) and their derivatives with respect to μ."""
        g = self.geometry
        fraction = self.inverse_sizes[:, None] / mu[None, :]
        dfraction = -fraction / mu[None, :]
        velocity = g.bulk_velocity - (1.0 - fraction) * g.stress_divergence / self.c
        dvelocity = dfraction * g.stress_divergence / self.c
        bulk_diffusivity = self.tau * g.pressure
        if self.diffusion == "class":
            return velocity, fraction * bulk_diffusivity, dvelocity, dfraction * bulk_diffusivity
        shape = velocity.shape
        return velocity, np.broadcast_to(bulk_diffusivity, shape), dvelocity, np.zeros(shape)

    def _solve_drift(
        self,
        base: np.ndarray,
        diffusivity: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        total: np.ndarray,
        guess: np.ndarray,
    ) -> np.ndarray:
        """Root W of ``Σ_k (a_k φ_kL − b_k φ_kU) = total`` on every face, by safeguarded Newton.

        The left side increases with W; the bracket below holds a sign change
        because ``a ≥ v``, ``b ≤ D/h`` for ``v ≥ 0`` and ``b ≥ −v``, ``a ≤ D/h`` for ``v ≤ 0``.
        """
        h = self.geometry.spacing
        exchange_rate = diffusivity / h
        low = -base.max(axis=0) - np.maximum(0.0, ((exchange_rate * lower).sum(axis=0) - total) / upper.sum(axis=0))
        high = -base.min(axis=0) + np.maximum(0.0, ((exchange_rate * upper).sum(axis=0) + total) / lower.sum(axis=0))
        drift = np.clip(guess, low, high)
        todo = np.arange(drift.size)
        for _ in range(MAX_DRIFT_ITERATIONS):
            fit = fitted_coefficients(base[:, todo] + drift[todo], diffusivity[:, todo], h[todo])
            lo, up = lower[:, todo], upper[:, todo]
            excess = (fit.a * lo - fit.b * up).sum(axis=0) - total[todo]
            slope = (fit.da_dv * lo - fit.db_dv * up).sum(axis=0)
            scale = (fit.a * lo + fit.b * up).sum(axis=0) + np.abs(total[todo])
            low[todo] = np.where(excess < 0, drift[todo], low[todo])
            high[todo] = np.where(excess > 0, drift[todo], high[todo])
            step = np.where(slope > 0, excess / np.where(slope > 0, slope, 1.0), np.inf)
            proposal = drift[todo] - step
            inside = (proposal > low[todo]) & (proposal < high[todo])
            proposal = np.where(inside, proposal, 0.5 * (low[todo] + high[todo]))
            width = high[todo] - low[todo]
            done = (np.abs(excess) <= 4 * np.finfo(float).eps * scale) | (
                width <= 4 * np.finfo(float).eps * np.abs(drift[todo])
            )
            drift[todo] = np.where(done, drift[todo], proposal)
            todo = todo[~done]
            if todo.size == 0:
                return drift
        raise FloatingPointError(f"the common drift did not converge on {todo.size} faces")

    def evaluate(self, phi: np.ndarray, drift_guess: np.ndarray | None = None) -> ExchangeState:
        """Fluxes, residual and Jacobian factors of the state ``phi`` (N, n_cells)."""
        g = self.geometry
        lower, upper = g.gather(phi)
        mu = self.face_moment(lower, upper)
        base, diffusivity, dbase, ddiffusivity = self._drift_and_diffusivity(mu)
        total = self.total_lower * lower.sum(axis=0) - self.total_upper * upper.sum(axis=0)
        guess = np.zeros(g.n_faces) if drift_guess is None else drift_guess
        drift = self._solve_drift(base, diffusivity, lower, upper, total, guess)
        fit = fitted_coefficients(base + drift, diffusivity, g.spacing)
        flux = fit.a * lower - fit.b * upper
        flux_drift = fit.da_dv * lower - fit.db_dv * upper
        flux_mu = flux_drift * dbase + fit.d_dD * (lower - upper) * ddiffusivity
        return ExchangeState(
            phi=phi,
            drift=drift,
            coefficients=fit,
            flux=flux,
            residual=(g.divergence @ flux.T).T,
            gross=(fit.a * lower + fit.b * upper) @ g.length,
            flux_mu=flux_mu,
            flux_drift=flux_drift,
            balance_lower=fit.a - self.total_lower,
            balance_upper=self.total_upper - fit.b,
            balance_mu=flux_mu.sum(axis=0),
            balance_drift=flux_drift.sum(axis=0),
        )

    def jacobian_product(self, state: ExchangeState, x: np.ndarray) -> np.ndarray:
        """``(∂ residual / ∂ φ) x`` for x of shape (N, n_cells), m²/s per unit fraction."""
        g = self.geometry
        lower, upper = g.gather(x)
        fit = state.coefficients
        dmu = self.face_moment(lower, upper)
        ddrift = (
            -(
                (state.balance_lower * lower).sum(axis=0)
                + (state.balance_upper * upper).sum(axis=0)
                + state.balance_mu * dmu
            )
            / state.balance_drift
        )
        dflux = fit.a * lower - fit.b * upper + state.flux_mu * dmu + state.flux_drift * ddrift
        return (g.divergence @ dflux.T).T
