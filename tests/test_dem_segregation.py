"""Direct segregation-velocity estimator (popbal.dem.segregation) on synthetic random walks of known drift and D."""

from __future__ import annotations

import numpy as np
import pytest

from popbal.dem.segregation import (
    block_sums,
    centred_velocities,
    coarse_edges,
    fit_through_origin,
    green_kubo_diffusivity,
    log_density_gradient,
    size_factor,
    unit_bootstrap,
    velocity_autocorrelation,
)

INTERVAL = 0.02  # s between frames, as in the DEM runs
HEIGHT = 0.1  # m, reflecting walls at z = 0 and z = HEIGHT
WIDTH = 0.1  # m, periodic in x (positions are not wrapped, like a track)
FLOW = 0.05  # m/s, uniform ū_x
DRIFT = -2e-3  # m/s, û_z (towards the base)
DIFFUSIVITY = 1e-4  # m²/s


def random_walks(rng: np.random.Generator, n_tracks: int, duration: float, substeps: int = 4) -> np.ndarray:
    """Tracks (n_frames, n_tracks, 2) of dX = (ū + û) dt + √(2D) dW with reflecting walls in z, started from the stationary density."""
    dt = INTERVAL / substeps
    n_frames = round(duration / INTERVAL)
    # stationary density ∝ exp(DRIFT z / D) on [0, HEIGHT]: sample it by inversion
    k = DRIFT / DIFFUSIVITY
    u = rng.random(n_tracks)
    z = np.log1p(u * np.expm1(k * HEIGHT)) / k
    x = rng.random(n_tracks) * WIDTH
    out = np.empty((n_frames, n_tracks, 2))
    kick = np.sqrt(2 * DIFFUSIVITY * dt)
    for frame in range(n_frames):
        for _ in range(substeps):
            x = x + FLOW * dt + kick * rng.standard_normal(n_tracks)
            z = z + DRIFT * dt + kick * rng.standard_normal(n_tracks)
            z = np.abs(z)
            z = np.where(z > HEIGHT, 2 * HEIGHT - z, z)
        out[frame, :, 0], out[frame, :, 1] = x, z
    return out


@pytest.fixture(scope="module")
def tracks() -> np.ndarray:
    # many short tracks started from the stationary density: P is then sampled well
    return random_walks(np.random.default_rng(7), n_tracks=1000, duration=40.0)


def block_averages(tracks: np.ndarray, lag: int):
    """Per-unit sums of w − ū on 10 mm layers (one column: the flow is uniform in x)."""
    samples = centred_velocities([tracks], INTERVAL, lag, unit_duration=10.0)
    x_edges = np.array([-1e3, 1e3])
    z_edges = coarse_edges(np.linspace(0.0, HEIGHT, 21), 2)
    return block_sums(samples, samples.velocity - np.array([FLOW, 0.0]), x_edges, z_edges), x_edges, z_edges


def observed_drift(sums, x_edges, z_edges, weights: np.ndarray | None = None) -> tuple[float, float]:
    """û_z (m/s) from the interior layers: w − ū + D ∇ln P, fitted on e_z; and the uncorrected mean w_z."""
    count, mean = sums.means(weights)
    gradient = log_density_gradient(count.reshape(sums.shape), x_edges, z_edges).reshape(-1, 2)
    gradient[:, 0] = 0.0  # one column, uniform in x: no x-gradient (the estimator gives NaN there)
    target = mean + DIFFUSIVITY * gradient
    interior = np.zeros(count.size, bool)
    interior[1:-1] = True  # leave out the layers at the walls (one-sided gradients, reflections)
    unit_z = np.tile([0.0, 1.0], (count.size, 1))
    fit = fit_through_origin(target, [unit_z], np.where(interior, count, 0.0))
    plain = float(np.average(mean[interior, 1], weights=count[interior]))
    return float(fit.coefficients[0]), plain


def test_estimator_recovers_the_drift_through_the_current_term(tracks):
    drift, plain = observed_drift(*block_averages(tracks, 5))
    # the current velocity w − ū vanishes in a steady state with reflecting walls
    assert abs(plain) < 0.1 * abs(DRIFT)
    # 10 % of the drift: the bootstrap below puts the statistical error at about 3 %
    assert drift == pytest.approx(DRIFT, rel=0.1)


def test_estimate_does_not_depend_on_the_lag(tracks):
    drifts = [observed_drift(*block_averages(tracks, lag))[0] for lag in (1, 5, 25)]
    # the same tracks at lags of 0.02, 0.1 and 0.5 s: differences well below the 10 % accuracy
    assert np.ptp(drifts) < 0.05 * abs(DRIFT)


def test_bootstrap_interval_covers_the_drift(tracks):
    sums, x_edges, z_edges = block_averages(tracks, 5)
    draws = unit_bootstrap([sums.counts.shape[0]], lambda w: observed_drift(sums, x_edges, z_edges, w[0])[0], 100, np.random.default_rng(3))
    low, high = np.percentile(draws, [2.5, 97.5])
    assert low < DRIFT < high
    # and it is an interval of the estimate's size, not of everything
    assert high - low < 0.3 * abs(DRIFT)


def test_diffusivity_from_the_velocity_autocorrelation(tracks):
    samples = centred_velocities([tracks[:, :60]], INTERVAL, 1, unit_duration=10.0)
    fluctuation = samples.velocity - samples.velocity.mean(axis=0)
    vacf = velocity_autocorrelation(samples.per_track(fluctuation), 10)
    d = green_kubo_diffusivity(vacf, INTERVAL)
    # x is free (5 %: 2 400 track-s); the reflecting walls in z lower the plateau a little (10 %)
    assert d[0] == pytest.approx(DIFFUSIVITY, rel=0.05)
    assert d[1] == pytest.approx(DIFFUSIVITY, rel=0.1)


def test_log_density_gradient_of_an_exponential():
    z_edges = np.linspace(0.0, 0.1, 11)
    centres = 0.5 * (z_edges[1:] + z_edges[:-1])
    counts = np.exp(-30.0 * centres)[None, :] * 1e6
    gradient = log_density_gradient(counts, np.array([0.0, 1.0]), z_edges)
    assert gradient[0, :, 1] == pytest.approx(-30.0)
    assert np.all(np.isnan(gradient[..., 0]))  # one column: no x-derivative
    counts[0, 4] = 0.0  # an empty block has no gradient, its neighbours go one-sided
    gradient = log_density_gradient(counts, np.array([0.0, 1.0]), z_edges)
    assert np.isnan(gradient[0, 4, 1])
    assert gradient[0, 3, 1] == pytest.approx(-30.0)


def test_size_factors_and_bad_input():
    assert size_factor("kinetic_stress", 2.0) == pytest.approx(0.5)
    assert size_factor("shear_gravity", np.e) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="unknown closure form"):
        size_factor("buoyancy", 2.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="lag_frames"):
        centred_velocities([np.zeros((10, 1, 2))], INTERVAL, 0)
    with pytest.raises(ValueError, match="too short"):
        centred_velocities([np.zeros((10, 1, 2))], INTERVAL, 5)
    with pytest.raises(ValueError, match="shape"):
        centred_velocities([np.zeros((10, 2))], INTERVAL, 1)
    with pytest.raises(ValueError, match="blocks have data"):
        fit_through_origin(np.zeros((3, 2)), [np.ones((3, 2))], np.zeros(3))
