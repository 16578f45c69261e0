r"""Fit any segregation law's named parameters to intruder histograms, with gradients.

The misfit is the KL divergence of the model from the observed cell probabilities, summed
over the sizes (the maximum-likelihood fit, :mod:`popbal.fitting.distances`). It is minimised
on the cheap, smooth solve: the exponential-fitting generator on the field's own grid, whose
gradient in ``ln θ`` comes from one adjoint solve per size (:mod:`popbal.fitting.law_gradient`),
by ``scipy.optimize.minimize(method="L-BFGS-B", jac=True)`` within positive bounds in
``ln θ``. The optimum is then checked with converged solves (:func:`popbal.steady_intruder`,
``resolution="auto"``): both misfits are reported, and a size whose converged solve is refused
(:class:`~popbal.AccuracyNotReached`) is listed, not fatal. A point whose field-grid solve
fails while the optimiser searches counts as a large misfit and is listed too.

A parameter is *unconstrained* when moving it by a factor e either way from the optimum (within
its bounds, the others held) changes the summed misfit by less than ``flatness``: its value is
then reported with that flag and no interval, never silently as a bound.

Uncertainty is a bootstrap: over resampling units (e.g. 30 s stretches of track) when the caller
passes the histograms per unit, each replicate drawing as many units as there are, with
replacement, for every size; otherwise over multinomial draws of the counts (optimistic for
correlated frames). Each replicate refits from the optimum (warm start). Units carrying a seed
label are also refitted seed by seed.

Examples
--------
>>> import popbal
>>> from popbal.fitting.observations import Observations
>>> field = popbal.perpetual_avalanche((31, 6))
>>> truth = popbal.SegregationModel(c=12.0, tau=2e-3)
>>> density = popbal.steady_intruder(field, [2.1], model=truth, resolution="field", scheme="exponential_fitting", estimate_error=False)
>>> observed = Observations(np.array([2.1]), density.density_xzs, "density")
>>> fit = fit_law(field, observed, popbal.SegregationModel(c=30.0, tau=2e-3), n_bootstrap=0, verify=False)
>>> round(fit.values["c"], 3)
12.0
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize
from scipy.special import rel_entr
from tqdm import tqdm

from popbal.checks import require_positive
from popbal.closures import SegregationModel
from popbal.errors import InputError, InputTypeError
from popbal.fields.kinematic import KinematicField, require_field
from popbal.fitting.distances import density_probabilities
from popbal.fitting.law_gradient import FieldGridMisfit
from popbal.fitting.law_parameters import law_parameters, parameter_value, resolve_parameter
from popbal.fitting.observations import Observations, observed_probabilities, resample, sample_sizes
from popbal.numerics.grid_design import DEFAULT_ACCURACY, AccuracyNotReached
from popbal.numerics.solver_threads import map_in_threads
from popbal.numerics.stationary import IllConditionedSteadyState
from popbal.solvers.results import IntruderDensity
from popbal.solvers.steady import steady_intruder

#: The misfit the optimiser sees at a point whose field-grid solve failed (misfits are at most ~1e3).
UNRESOLVED_MISFIT = 1e12
#: Default bounds of a parameter: its starting value divided and multiplied by this.
BOUND_FACTOR = 1e3
#: A parameter within this of a bound in ln θ lies on it.
BOUND_TOLERANCE = 1e-6


@dataclass(frozen=True, eq=False)
class LawFit:
    """Result of :func:`fit_law`.

    Attributes
    ----------
    names : tuple of str
        Canonical names of the fitted parameters.
    values : dict
        Best-fit value of each parameter (its own units: c in 1/s, τ in s, B dimensionless).
    size_ratios : ndarray, shape (ns,)
    misfit : float
        Summed KL at the optimum on the field grid (exponential fitting), nats per count.
    per_size_misfit : ndarray, shape (ns,)
    gradient : ndarray, shape (n_parameters,)
        ``∂M/∂ln θ`` at the optimum (near zero inside the bounds).
    bounds : dict
        ``(low, high)`` of every parameter.
    on_bound : dict
        Whether each parameter lies on a bound.
    constrained : dict
        False for a parameter whose misfit is flat (see the module docstring).
    flatness_rise : dict
        The largest misfit rise of a factor-e move of each parameter.
    intervals : dict
        Bootstrap percentile interval of each parameter at ``confidence``; None without
        bootstrap or for an unconstrained parameter.
    confidence : float
    bootstrap : ndarray, shape (n_bootstrap, n_parameters)
        The replicates' values.
    bootstrap_kind : {"units", "multinomial", "none"}
    per_seed : dict
        Seed label → ``{"values": {...}, "sizes": [...], "misfit": float}`` (units with labels only).
    converged_misfit : ndarray, shape (ns,)
        KL of the converged solve (``resolution="auto"``) at the optimum; NaN where refused or not verified.
    refused : list of dict
        Sizes whose converged solve was refused, with the reason.
    unresolved : list of dict
        Points whose field-grid solve failed during the optimisation or the bootstrap.
    models : tuple of SegregationModel
        The fitted model of every size.
    n_evaluations, n_solves : int
        Misfit evaluations and field-grid solves (each one size).
    timings : dict
        Wall and CPU seconds of the fit, the bootstrap and the verification.
    message : str
        The optimiser's message at the optimum.
    """

    names: tuple[str, ...]
    values: dict[str, float]
    size_ratios: np.ndarray
    misfit: float
    per_size_misfit: np.ndarray
    gradient: np.ndarray
    bounds: dict[str, tuple[float, float]]
    on_bound: dict[str, bool]
    constrained: dict[str, bool]
    flatness_rise: dict[str, float]
    intervals: dict[str, tuple[float, float] | None]
    confidence: float
    bootstrap: np.ndarray
    bootstrap_kind: str
    per_seed: dict[str, dict[str, Any]]
    converged_misfit: np.ndarray
    refused: list[dict[str, Any]]
    unresolved: list[dict[str, Any]]
    models: tuple[SegregationModel, ...]
    n_evaluations: int
    n_solves: int
    timings: dict[str, float]
    message: str

    @property
    def unconstrained(self) -> tuple[str, ...]:
        """Names of the parameters the data cannot constrain."""
        return tuple(name for name in self.names if not self.constrained[name])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        converged = [None if not math.isfinite(m) else float(m) for m in self.converged_misfit]
        return {
            "parameters": {
                name: {
                    "value": self.values[name],
                    "interval": None if self.intervals[name] is None else list(self.intervals[name]),
                    "bounds": list(self.bounds[name]),
                    "on_bound": self.on_bound[name],
                    "constrained": self.constrained[name],
                    "flatness_rise": self.flatness_rise[name],
                }
                for name in self.names
            },
            "misfit_field_grid": self.misfit,
            "misfit_converged": None if None in converged else float(sum(converged)),
            "sizes": [
                {"size_ratio": float(r), "misfit_field_grid": float(m), "misfit_converged": c, "tau": model.tau}
                for r, m, c, model in zip(self.size_ratios, self.per_size_misfit, converged, self.models)
            ],
            "gradient": self.gradient.tolist(),
            "confidence": self.confidence,
            "bootstrap": {"kind": self.bootstrap_kind, "n": int(self.bootstrap.shape[0])},
            "per_seed": self.per_seed,
            "refused": self.refused,
            "unresolved": self.unresolved,
            "model": self.models[0].record(),
            "n_evaluations": self.n_evaluations,
            "n_solves": self.n_solves,
            "timings_s": self.timings,
            "message": self.message,
        }


def fit_law(
    field: KinematicField,
    observations: Observations,
    model: SegregationModel | Sequence[SegregationModel],
    parameters: Sequence[str] | None = None,
    *,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    units: Sequence[np.ndarray] | None = None,
    unit_seeds: Sequence[np.ndarray] | None = None,
    n_bootstrap: int = 100,
    confidence: float = 0.95,
    seed: int | np.random.Generator | None = None,
    flatness: float = 1e-4,
    verify: bool = True,
    accuracy: float = DEFAULT_ACCURACY,
    progress: bool = False,
) -> LawFit:
    """The named parameters of a model that minimise the summed KL misfit to observed histograms.

    Parameters
    ----------
    field : KinematicField
        Kinematics the observations were made in; they share its grid.
    observations : Observations
        Sizes s/s̄ (ns,) and counts or densities (nx, nz, ns) on the field's grid
        (:func:`popbal.load_observations`).
    model : SegregationModel or sequence of them
        The starting model, or one per size (e.g. each with its measured τ); the fitted
        parameters are set alike on all, the rest is held.
    parameters : sequence of str, optional
        Names to fit (:mod:`popbal.fitting.law_parameters`): ``"c"``, ``"tau"``,
        ``"segregation.B"``, ``"segregation.1.B"``, ``"diffusivity.size_exponent"``, ...
        Default: the law's own coefficients (c of a kinetic-stress term, every term's B).
    bounds : mapping, optional
        ``name → (low, high)``, both > 0, in the parameter's units; default
        ``start / 1000, start · 1000``.
    units : sequence of ndarray, optional
        Per size, the counts of each resampling unit, shape (n_units, n_active) over the
        grid's active cells or (n_units, nx, nz) (e.g. ``popbal.dem.unit_histograms(...).counts``).
        The bootstrap then resamples units.
    unit_seeds : sequence of ndarray, optional
        Per size, the seed (run) label of each unit, shape (n_units,): adds a refit per seed.
    n_bootstrap : int
        Replicates (0: no interval).
    confidence : float
        Coverage of the percentile intervals, in (0, 1).
    seed : int or Generator, optional
        Seed of the resampling.
    flatness : float
        A factor-e move of a parameter that raises the summed KL by less than this (nats per
        count) leaves it unconstrained.
    verify : bool
        Check the optimum with converged solves (``resolution="auto"`` at ``accuracy``).
    accuracy : float
        Width accuracy of the converged check.
    progress : bool
        Show a progress bar of the bootstrap.

    Returns
    -------
    LawFit

    Raises
    ------
    InputError
        Unknown parameter names, bad bounds, observations off the field's grid, or a start
        point that cannot be solved on the field's grid.
    """
    field = require_field(field)
    if not isinstance(observations, Observations):
        raise InputTypeError(
            f"observations must be a popbal.Observations (see popbal.load_observations), got {type(observations).__name__}"
        )
    ratios = np.atleast_1d(np.asarray(observations.size_ratios, dtype=float))
    models = _models(model, ratios.size)
    names = tuple(resolve_parameter(models[0], name).name for name in (law_parameters(models[0]) if parameters is None else parameters))
    if not names or len(set(names)) != len(names):
        raise InputError(f"give at least one parameter to fit, each once; got {list(names)!r}")
    values = np.asarray(observations.values, dtype=float)
    values = values[..., None] if values.ndim == 2 else values
    if values.shape != field.shape + (ratios.size,):
        raise InputError(f"observations must have shape {field.shape + (ratios.size,)} (one layer per size), got {values.shape}")
    observed = observed_probabilities(field.grid, values, observations.kind)
    if not 0 < confidence < 1:
        raise InputError(f"confidence must lie in (0, 1), got {confidence!r}")
    if isinstance(n_bootstrap, bool) or not isinstance(n_bootstrap, int | np.integer) or n_bootstrap < 0:
        raise InputError(f"n_bootstrap must be an integer ≥ 0, got {n_bootstrap!r}")
    flatness = require_positive("flatness", flatness)
    start = np.array([parameter_value(models[0], name) for name in names])
    log_bounds = _log_bounds(names, start, bounds or {})
    unit_counts = _units(field, units, ratios.size) if units is not None else None
    seeds = _seeds(unit_seeds, unit_counts) if unit_seeds is not None else None
    totals = sample_sizes(field.grid, values, observations.kind) if n_bootstrap and unit_counts is None else None

    problem = FieldGridMisfit(field, ratios, models, names)
    search = _Search(problem, log_bounds)
    timings: dict[str, float] = {}
    clock = _Clock()
    try:
        problem.evaluate(np.log(start), observed, gradient=False)
    except (IllConditionedSteadyState, FloatingPointError) as error:
        raise InputError(
            f"the starting point {dict(zip(names, start.tolist()))} cannot be solved on the field's grid ({error}); start elsewhere"
        ) from error
    best, message = search.minimise(observed, np.log(start))
    at_best = problem.evaluate(best, observed)
    misfit = float(at_best.misfit.sum())
    rise = {name: search.rise(observed, best, j, misfit) for j, name in enumerate(names)}
    timings.update(clock.lap("fit"))

    rng = np.random.default_rng(seed)
    replicates = np.zeros((n_bootstrap, len(names)))
    kind = "none" if not n_bootstrap else ("units" if unit_counts is not None else "multinomial")
    for b in tqdm(range(n_bootstrap), desc="bootstrap", disable=not progress or not n_bootstrap):
        resampled = _resample_units(rng, unit_counts) if unit_counts is not None else resample(rng, totals, observed)
        replicates[b] = np.exp(search.minimise(resampled, best)[0])
    per_seed = _per_seed_fits(search, unit_counts, seeds, best) if seeds is not None else {}
    timings.update(clock.lap("bootstrap"))

    fitted = tuple(problem.model_at(k, best) for k in range(ratios.size))
    converged, refused = _converged_misfits(field, ratios, fitted, observed, accuracy) if verify else (np.full(ratios.size, np.nan), [])
    timings.update(clock.lap("verification"))

    tails = 100 * np.array([(1 - confidence) / 2, (1 + confidence) / 2])
    constrained = {name: rise[name] >= flatness for name in names}
    intervals = {
        name: tuple(np.percentile(replicates[:, j], tails).tolist()) if n_bootstrap and constrained[name] else None
        for j, name in enumerate(names)
    }
    return LawFit(
        names=names,
        values={name: parameter_value(fitted[0], name) for name in names},
        size_ratios=ratios,
        misfit=misfit,
        per_size_misfit=at_best.misfit,
        gradient=at_best.gradient.sum(axis=0),
        bounds={name: tuple(np.exp(log_bounds[j]).tolist()) for j, name in enumerate(names)},
        on_bound={name: bool(np.min(np.abs(best[j] - np.asarray(log_bounds[j]))) < BOUND_TOLERANCE) for j, name in enumerate(names)},
        constrained=constrained,
        flatness_rise=rise,
        intervals=intervals,
        confidence=float(confidence),
        bootstrap=replicates,
        bootstrap_kind=kind,
        per_seed=per_seed,
        converged_misfit=converged,
        refused=refused,
        unresolved=search.unresolved,
        models=fitted,
        n_evaluations=problem.evaluations,
        n_solves=problem.solves,
        timings=timings,
        message=message,
    )


class _Search:
    """L-BFGS-B in ln θ on a :class:`FieldGridMisfit`, recording the points it could not solve."""

    def __init__(self, problem: FieldGridMisfit, log_bounds: list[tuple[float, float]]) -> None:
        self.problem, self.log_bounds = problem, log_bounds
        self.unresolved: list[dict[str, Any]] = []

    def objective(self, x: np.ndarray, observed: np.ndarray, sizes: Sequence[int] | None) -> tuple[float, np.ndarray]:
        try:
            evaluation = self.problem.evaluate(x, observed, sizes)
        except (IllConditionedSteadyState, FloatingPointError) as error:
            self.unresolved.append({**dict(zip(self.problem.names, np.exp(x).tolist())), "reason": str(error)})
            return UNRESOLVED_MISFIT, np.zeros_like(x)
        rows = slice(None) if sizes is None else list(sizes)
        return float(evaluation.misfit[rows].sum()), evaluation.gradient[rows].sum(axis=0)

    def minimise(self, observed: np.ndarray, x0: np.ndarray, sizes: Sequence[int] | None = None) -> tuple[np.ndarray, str]:
        """The optimum in ln θ from ``x0``, and the optimiser's message."""
        result = minimize(
            self.objective,
            x0,
            args=(observed, sizes),
            jac=True,
            method="L-BFGS-B",
            bounds=self.log_bounds,
            options={"ftol": 1e-13, "gtol": 1e-9, "maxiter": 200},
        )
        return np.asarray(result.x, dtype=float), str(result.message)

    def rise(self, observed: np.ndarray, best: np.ndarray, j: int, misfit: float) -> float:
        """Largest rise of the summed misfit when ln θ_j moves by ±1 (clipped to its bounds)."""
        rises = []
        for step in (-1.0, 1.0):
            x = best.copy()
            x[j] = float(np.clip(best[j] + step, *self.log_bounds[j]))
            if x[j] != best[j]:
                rises.append(self.objective(x, observed, None)[0] - misfit)
        return float(max(rises)) if rises else 0.0


class _Clock:
    """Wall and CPU time between laps."""

    def __init__(self) -> None:
        self.wall, self.cpu = time.perf_counter(), time.process_time()

    def lap(self, name: str) -> dict[str, float]:
        wall, cpu = time.perf_counter(), time.process_time()
        out = {f"{name}_wall": wall - self.wall, f"{name}_cpu": cpu - self.cpu}
        self.wall, self.cpu = wall, cpu
        return out


def _models(model: SegregationModel | Sequence[SegregationModel], n_sizes: int) -> tuple[SegregationModel, ...]:
    models = (model,) * n_sizes if isinstance(model, SegregationModel) else tuple(model)
    if len(models) != n_sizes or not all(isinstance(m, SegregationModel) for m in models):
        raise InputError(f"model must be a popbal.SegregationModel or one per size ({n_sizes}), got {model!r}")
    return models


def _log_bounds(names: Sequence[str], start: np.ndarray, bounds: Mapping[str, tuple[float, float]]) -> list[tuple[float, float]]:
    unknown = sorted(set(bounds) - set(names))
    if unknown:
        raise InputError(f"bounds given for parameters not fitted: {', '.join(unknown)} (fitted: {', '.join(names)})")
    out = []
    for name, value in zip(names, start):
        if not value > 0:
            raise InputError(f"{name} starts at {value!r}; a fit in ln θ needs a positive start: set it in the model first")
        low, high = bounds.get(name, (value / BOUND_FACTOR, value * BOUND_FACTOR))
        low, high = require_positive(f"lower bound of {name}", low), require_positive(f"upper bound of {name}", high)
        if not low <= value <= high or low >= high:
            raise InputError(f"bounds of {name} must satisfy low < high and contain its start {value:g}, got ({low:g}, {high:g})")
        out.append((math.log(low), math.log(high)))
    return out


def _units(field: KinematicField, units: Sequence[np.ndarray], n_sizes: int) -> list[np.ndarray]:
    if len(units) != n_sizes:
        raise InputError(f"units must hold one array per size ({n_sizes}), got {len(units)}")
    out = []
    for k, counts in enumerate(units):
        array = np.asarray(counts, dtype=float)
        if array.ndim == 3 and array.shape[1:] == field.shape:
            array = array[:, field.grid.mask]
        if array.ndim != 2 or array.shape[1] != int(field.grid.mask.sum()) or array.shape[0] < 2:
            raise InputError(f"units of size {k} must have shape (n_units ≥ 2, n_active) or (n_units, nx, nz), got {np.shape(counts)}")
        if np.any(array < 0) or not np.any(array.sum(axis=1) > 0):
            raise InputError(f"units of size {k} must hold non-negative counts, not all empty")
        out.append(array)
    return out


def _seeds(unit_seeds: Sequence[np.ndarray], unit_counts: list[np.ndarray] | None) -> list[np.ndarray]:
    if unit_counts is None:
        raise InputError("unit_seeds label the units: pass units as well")
    seeds = [np.asarray(labels) for labels in unit_seeds]
    if len(seeds) != len(unit_counts) or any(s.shape != (c.shape[0],) for s, c in zip(seeds, unit_counts)):
        raise InputError("unit_seeds must hold, per size, one label per unit (shape (n_units,))")
    return seeds


def _probabilities(counts: np.ndarray) -> np.ndarray:
    return counts / counts.sum()


def _resample_units(rng: np.random.Generator, unit_counts: list[np.ndarray]) -> np.ndarray:
    """Observed probabilities (n_active, ns) of one draw of as many units as there are, with replacement, per size."""
    columns = []
    for counts in unit_counts:
        n = counts.shape[0]
        weights = np.bincount(rng.integers(0, n, n), minlength=n)
        columns.append(_probabilities(weights @ counts))
    return np.stack(columns, axis=1)


def _per_seed_fits(search: _Search, unit_counts: list[np.ndarray], seeds: list[np.ndarray], best: np.ndarray) -> dict[str, dict[str, Any]]:
    """A refit from the optimum on each seed's units alone (the sizes that have that seed)."""
    out = {}
    n_active = unit_counts[0].shape[1]
    for label in sorted({label for labels in seeds for label in labels.tolist()}, key=str):
        observed = np.zeros((n_active, len(unit_counts)))
        sizes = []
        for k, (counts, labels) in enumerate(zip(unit_counts, seeds)):
            chosen = counts[labels == label].sum(axis=0)
            if chosen.sum() > 0:
                observed[:, k] = _probabilities(chosen)
                sizes.append(k)
        x, _ = search.minimise(observed, best, sizes)
        values = dict(zip(search.problem.names, np.exp(x).tolist()))
        out[str(label)] = {
            "values": values,
            "sizes": [float(search.problem.size_ratios[k]) for k in sizes],
            "misfit": search.objective(x, observed, sizes)[0],
        }
    return out


def _converged_misfits(
    field: KinematicField, ratios: np.ndarray, models: Sequence[SegregationModel], observed: np.ndarray, accuracy: float
) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """KL of the converged solve of every size at the optimum (the sizes side by side,
    :mod:`popbal.numerics.solver_threads`); refused sizes are NaN and listed."""

    def converged(task: tuple[float, SegregationModel]) -> IntruderDensity | dict[str, Any]:
        ratio, model = task
        try:
            return steady_intruder(field, float(ratio), model=model, accuracy=accuracy)
        except (AccuracyNotReached, IllConditionedSteadyState) as error:
            return {"size_ratio": float(ratio), "reason": str(error)}

    misfits, refused = np.full(ratios.size, np.nan), []
    for k, outcome in enumerate(map_in_threads(converged, list(zip(ratios, models)))):
        if isinstance(outcome, dict):
            refused.append(outcome)
            continue
        model_probabilities = density_probabilities(field.grid, outcome.density_xzs)[:, 0]
        misfits[k] = float(np.sum(rel_entr(observed[:, k], np.maximum(model_probabilities, np.finfo(float).tiny))))
    return misfits, refused
