r"""The observed segregation velocity on blocks regressed on the candidate closures, with resampled intervals.

The target is :math:`\hat u_\text{obs}` of :func:`popbal.dem.velocity_study.observe_blocks`
(m/s, per block and component); the fits go through the origin
(:func:`popbal.dem.segregation.fit_through_origin`), block-weighted by the sample counts on
one block selection (a mask):

- each form alone, :math:`\hat u_\text{obs} \approx \beta F` (β in s for the kinetic-stress
  forms, whose F is in m/s², dimensionless for the gravity ones), and the same form beside
  ∇ln P on w − ū (the diffusivity fitted, −D in m²/s);
- pairs of forms together (two coefficients);
- the sample-weighted mean of :math:`\hat u_\text{obs}`.

:func:`fits_with_intervals` adds the block bootstrap (resampling the units of every part
apart, :func:`popbal.dem.segregation.unit_bootstrap`), the fit of each run (the g-th run
of every part together) and of each track of a single part.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from popbal.dem.segregation import FORMS, FormName, fit_through_origin, unit_bootstrap
from popbal.dem.velocity_study import ObservedBlocks
from popbal.errors import InputError

#: Two forms fitted together.
Pair = tuple[FormName, FormName]
#: The percentiles of a 95 % interval.
PERCENTILES = (2.5, 97.5)


def pair_name(pair: Pair) -> str:
    """``"a + b"``: the key of a pair in the result records."""
    return " + ".join(pair)


@dataclass(frozen=True, eq=False)
class FormFit:
    """One form fitted alone.

    Attributes
    ----------
    coefficient : float
        β of û_obs ≈ β F (s for the kinetic-stress forms, dimensionless for the gravity ones).
    r2, r2_uncentred : float
        Centred and uncentred R² of that fit.
    n_blocks : int
        Blocks with data.
    mean_feature : ndarray, shape (2,)
        Sample-weighted mean of F (times the size factor) over the blocks with a finite target.
    joint_coefficient : float
        β of w − ū ≈ β F − D ∇ln P (D fitted).
    joint_minus_D : float
        The fitted −D, m²/s.
    joint_r2 : float
        Centred R² of the joint fit.
    """

    coefficient: float
    r2: float
    r2_uncentred: float
    n_blocks: int
    mean_feature: np.ndarray
    joint_coefficient: float
    joint_minus_D: float
    joint_r2: float


@dataclass(frozen=True, eq=False)
class PairFit:
    """Two forms fitted together: coefficients (2,), centred and uncentred R²."""

    coefficients: np.ndarray
    r2: float
    r2_uncentred: float


@dataclass(frozen=True, eq=False)
class BlockFits:
    """Every fit on one block selection.

    Attributes
    ----------
    mean_observed : ndarray, shape (2,)
        Sample-weighted mean of û_obs over the selected blocks with data, m/s.
    samples : float
        Total block weight (samples) of those blocks.
    forms : dict of str to FormFit
        Each form of :data:`~popbal.dem.segregation.FORMS` alone.
    pairs : dict of str to PairFit
        The pairs asked for, keyed by :func:`pair_name`.
    """

    mean_observed: np.ndarray
    samples: float
    forms: dict[str, FormFit]
    pairs: dict[str, PairFit]

    def statistic(self) -> np.ndarray:
        """What the bootstrap resamples: each form's β, then each pair's two β, then the two components of the mean û_obs."""
        values = [fit.coefficient for fit in self.forms.values()]
        values += [b for fit in self.pairs.values() for b in fit.coefficients]
        return np.asarray(values + list(self.mean_observed), dtype=float)


def fit_blocks(blocks: ObservedBlocks, mask: np.ndarray, pairs: Sequence[Pair] = ()) -> BlockFits:
    """Each form alone, the ``pairs``, and each form beside ∇ln P, on the blocks of ``mask``.

    Parameters
    ----------
    blocks : ObservedBlocks
        û_obs and the forms of one or several parts (:func:`popbal.dem.velocity_study.observe_blocks`).
    mask : ndarray of bool, shape (nbx, nbz)
        The blocks used (the same for every part).
    pairs : sequence of (str, str)
        Forms fitted two at a time.
    """
    if blocks.count.size != mask.size * blocks.n_parts:
        raise InputError(f"the mask has {mask.size} blocks, the observations {blocks.count.size} rows for {blocks.n_parts} part(s)")
    w = np.where(np.tile(mask.ravel(), blocks.n_parts), blocks.count, 0.0)
    good = (w > 0) & np.all(np.isfinite(blocks.target), axis=1)
    mean_observed = np.average(blocks.target[good], axis=0, weights=w[good])
    pair_fits = {}
    for pair in pairs:
        both = fit_through_origin(blocks.target, [blocks.feature(name) for name in pair], w)
        pair_fits[pair_name(pair)] = PairFit(both.coefficients, both.r2, both.r2_uncentred)
    forms = {}
    for name in FORMS:
        feature = blocks.feature(name)
        alone = fit_through_origin(blocks.target, [feature], w)
        joint = fit_through_origin(blocks.plain, [feature, blocks.gradient], w)
        forms[name] = FormFit(
            coefficient=float(alone.coefficients[0]),
            r2=alone.r2,
            r2_uncentred=alone.r2_uncentred,
            n_blocks=alone.n_blocks,
            mean_feature=np.average(feature[good], axis=0, weights=w[good]),
            joint_coefficient=float(joint.coefficients[0]),
            joint_minus_D=float(joint.coefficients[1]),
            joint_r2=joint.r2,
        )
    return BlockFits(mean_observed, float(w[good].sum()), forms, pair_fits)


@dataclass(frozen=True, eq=False)
class FitsWithIntervals:
    """The fits of all the data, their bootstrap replicates and the fits of each run and each track.

    Attributes
    ----------
    fits : BlockFits
        All units at weight 1.
    draws : ndarray, shape (n_resamples, n_statistics)
        :meth:`BlockFits.statistic` of every bootstrap resample.
    per_run : list of BlockFits
        The units of run g of every part alone, g = 0, 1, ...
    per_track : list of BlockFits
        The units of each track alone (for a single part with ``track_of_unit``; else empty).
    """

    fits: BlockFits
    draws: np.ndarray
    per_run: list[BlockFits]
    per_track: list[BlockFits]

    def _column(self, name: str) -> int:
        return list(self.fits.forms).index(name)

    def interval(self, name: str) -> list[float]:
        """95 % bootstrap interval of one form's β."""
        return np.percentile(self.draws[:, self._column(name)], PERCENTILES).tolist()

    def bootstrap_positive(self, name: str) -> float:
        """Share of the resamples in which one form's β is positive."""
        return float(np.mean(self.draws[:, self._column(name)] > 0))

    def pair_intervals(self, pair: Pair) -> list[list[float]]:
        """95 % bootstrap intervals of a pair's two β, ``[[low, high], [low, high]]``."""
        start = len(self.fits.forms) + 2 * list(self.fits.pairs).index(pair_name(pair))
        return np.percentile(self.draws[:, start : start + 2], PERCENTILES, axis=0).T.tolist()

    def mean_observed_interval(self) -> list[list[float]]:
        """95 % bootstrap intervals of the mean û_obs, x and z, m/s."""
        start = len(self.fits.forms) + 2 * len(self.fits.pairs)
        return np.percentile(self.draws[:, start : start + 2], PERCENTILES, axis=0).T.tolist()


def fits_with_intervals(
    observe: Callable[[list[np.ndarray | None]], ObservedBlocks],
    unit_groups: Sequence[np.ndarray],
    mask: np.ndarray,
    rng: np.random.Generator,
    n_resamples: int,
    *,
    pairs: Sequence[Pair] = (),
    track_of_unit: np.ndarray | None = None,
) -> FitsWithIntervals:
    """:func:`fit_blocks` on all the data, on block-bootstrap resamples, per run and per track.

    Parameters
    ----------
    observe : callable
        Unit weights (one array of shape (n_units,) per part, or None for all 1) →
        :class:`~popbal.dem.velocity_study.ObservedBlocks`.
    unit_groups : sequence of ndarray of int
        The run (seed) of each unit, one array per part (``BlockSums.unit_group``).
    mask : ndarray of bool, shape (nbx, nbz)
    rng : numpy.random.Generator
        Draws the resamples (the units of every part apart).
    n_resamples : int
    pairs : sequence of (str, str)
    track_of_unit : ndarray of int, shape (n_units,), optional
        The track of each unit of a single part: each track is then fitted alone too.
    """
    everything: list[np.ndarray | None] = [None] * len(unit_groups)
    fits = fit_blocks(observe(everything), mask, pairs)
    draws = unit_bootstrap(
        [group.size for group in unit_groups],
        lambda weights: fit_blocks(observe(weights), mask, pairs).statistic(),
        n_resamples,
        rng,
    )

    def alone(select: list[np.ndarray]) -> BlockFits:
        return fit_blocks(observe([s.astype(float) for s in select]), mask, pairs)

    per_run = [alone([group == g for group in unit_groups]) for g in np.unique(np.concatenate(list(unit_groups)))]
    per_track = []
    if track_of_unit is not None:
        if len(unit_groups) != 1:
            raise InputError("the fits per track need a single part")
        per_track = [alone([track_of_unit == t]) for t in np.unique(track_of_unit)]
    return FitsWithIntervals(fits, draws, per_run, per_track)


# --------------------------------------------------------------------------- c = 1/β of a kinetic-stress fit
def inverse_interval(interval: Sequence[float] | None) -> list[float] | None:
    """Interval of 1/β from that of β; None when it contains 0 (then 1/β is unbounded)."""
    if interval is None or interval[0] * interval[1] <= 0:
        return None
    return sorted([1.0 / interval[1], 1.0 / interval[0]])


@dataclass(frozen=True)
class DirectDragRate:
    """The drag rate c = 1/β (1/s) of a kinetic-stress coefficient β (s) fitted to the observed segregation velocity.

    Attributes
    ----------
    beta : float
        β, s.
    beta_interval : list of float or None
        Its bootstrap interval.
    beta_per_run : list of float
        β of each run alone.
    c : float
        1/β, 1/s (negative: large grains towards lower K).
    c_interval : list of float or None
        :func:`inverse_interval` of ``beta_interval``.
    c_per_run : list of float
        1/β of each run.
    r2 : float
        Centred R² of the fit.
    """

    beta: float
    beta_interval: list[float] | None
    beta_per_run: list[float]
    c: float
    c_interval: list[float] | None
    c_per_run: list[float]
    r2: float

    def to_dict(self) -> dict[str, Any]:
        """The attributes, in order."""
        return {name: getattr(self, name) for name in ("beta", "beta_interval", "beta_per_run", "c", "c_interval", "c_per_run", "r2")}


def direct_drag_rate(beta: float, interval: Sequence[float] | None, per_run: Sequence[float], r2: float) -> DirectDragRate:
    """c = 1/β with its intervals (the bootstrap's inverted, each run's) from a kinetic-stress fit of β (s)."""
    return DirectDragRate(
        beta=beta,
        beta_interval=None if interval is None else list(interval),
        beta_per_run=list(per_run),
        c=1.0 / beta,
        c_interval=inverse_interval(interval),
        c_per_run=[1.0 / b for b in per_run],
        r2=r2,
    )
