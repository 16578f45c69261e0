"""Input checks that raise errors naming the offending argument."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np


def require_shape(name: str, array: np.ndarray, shape: tuple[int, ...]) -> None:
    """Raise ``ValueError`` unless ``array`` has exactly ``shape``."""
    if np.shape(array) != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got {np.shape(array)}")


def require_finite(name: str, array: np.ndarray) -> None:
    """Raise ``ValueError`` if ``array`` holds NaN or inf, naming the first bad index."""
    array = np.asarray(array, dtype=float)
    bad = ~np.isfinite(array)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"{name} contains NaN or inf ({int(bad.sum())} values, first at index {index})")


def require_positive(name: str, value: Any) -> float:
    """Return ``value`` as float, raising unless it is a finite number > 0."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number > 0, got {value!r}") from None
    if not np.isfinite(number) or number <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return number


def require_choice(name: str, value: Any, choices: Iterable[str]) -> str:
    """Raise ``ValueError`` unless ``value`` is one of ``choices``."""
    choices = tuple(choices)
    if value not in choices:
        raise ValueError(f"unknown {name} {value!r}; choose one of {', '.join(map(repr, choices))}")
    return value


def require_time_stepping(t_end: Any, dt: Any, n_snapshots: Any) -> tuple[float, float, int]:
    """Validated ``(t_end, dt, n_snapshots)`` of a transient run: times > 0, at least 2 snapshots."""
    t_end = require_positive("t_end", t_end)
    dt = require_positive("dt", dt)
    if int(n_snapshots) < 2:
        raise ValueError(f"n_snapshots must be ≥ 2, got {n_snapshots!r}")
    return t_end, dt, int(n_snapshots)
