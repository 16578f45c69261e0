"""Memory estimates made before a large allocation, and the refusal when they do not fit.

A grid of ``nx × nz`` cells costs a fixed number of bytes per cell for the
kinematic field and a solver-dependent number for the solve. The figures below
are peak resident memory measured on a 1000 × 200 perpetual avalanche (2e5
cells), rounded up; :func:`require_memory` refuses a task whose estimate
exceeds :data:`USABLE_FRACTION` of the memory available now, within
microseconds and before anything is allocated.

>>> estimate = task_memory_estimate((100_000, 100_000), "steady")
>>> f"{estimate:.1e} bytes"
'2.8e+13 bytes'
"""

from __future__ import annotations

import math
import os
from typing import Literal, get_args

import numpy as np

from popbal.errors import InputError, PopbalError

#: What a task does on its grid: build the field only, solve a steady state, step in
#: time (one LU factorisation), track markers or FTLE seeds, or solve a mixture.
Task = Literal["field", "steady", "evolve", "lagrangian", "mixture"]
TASKS: tuple[str, ...] = get_args(Task)

#: Bytes per cell of a :class:`~popbal.fields.kinematic.KinematicField` and its grid
#: (measured 125 B per cell at 2e5 and 8e5 cells), plus a figure of the cells
#: (measured 102 B per cell for one density panel with streamlines).
FIELD_BYTES_PER_CELL = 160.0
FIGURE_BYTES_PER_CELL = 120.0
#: Bytes per cell of the iterative (multilevel) steady solve (measured 1990 at 2e5 cells).
ITERATIVE_BYTES_PER_CELL = 2500.0
#: Bytes per cell of the marker and FTLE interpolation tables (measured 1320 at 2e5 cells).
LAGRANGIAN_BYTES_PER_CELL = 1500.0
#: Steady mixture Newton solve: ``a + b k`` bytes per cell for k size classes (measured above the
#: interpreter's baseline by ``validation/bench_mixture.py``, whose lines print each case's peak RSS and its RSS
#: before the solve; the peak of ``bench_mixture.md`` less 175 MB, the largest row of each k: 220, 538, 1 221 and
#: 3 355 MB for k = 4, 16, 64 and 256 on 12 400 cells, i.e. 17 700 … 271 000 B per cell, with the
#: preconditioner's groups factorised two at a time; a and b bound every point, by 7 % where closest, at 64).
MIXTURE_BYTES_PER_CELL = 32_000.0
MIXTURE_BYTES_PER_CELL_AND_CLASS = 1_150.0
#: Bytes per LU non-zero including SuperLU's working memory (measured: 4.0 GB peak for
#: 1.3e8 non-zeros at 1.6 million cells), and the fill per cell, 6 log₂ n (measured
#: 13–82 non-zeros per cell from 744 to 1.6 million cells: this bounds it from above).
BYTES_PER_LU_NONZERO = 30.0
#: Share of the available memory a task may plan to use (the rest is left to the system).
USABLE_FRACTION = 0.8


class InsufficientMemoryError(PopbalError, MemoryError):
    """A task whose estimated memory exceeds what is available; the message gives both."""


def available_memory() -> float:
    """Physical memory available now, bytes (from sysconf; infinite where unknown)."""
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return float("inf")


def direct_memory_estimate(n_cells: int) -> float:
    """Upper estimate of the memory of a SuperLU factorisation on ``n_cells`` unknowns, bytes."""
    return BYTES_PER_LU_NONZERO * 6.0 * np.log2(max(n_cells, 2)) * n_cells


def task_memory_estimate(shape: tuple[int, int], task: Task = "steady", *, n_classes: int = 1) -> float:
    """Peak memory of building a field on ``shape`` cells and running ``task`` on it, bytes.

    Parameters
    ----------
    shape : (int, int)
        Cells ``(nx, nz)``.
    task : {"field", "steady", "evolve", "lagrangian", "mixture"}
        ``steady`` assumes the solver ``auto`` chooses: SuperLU where its factors fit in
        half the available memory, else the iterative solve.
    n_classes : int
        Size classes of a mixture (``task="mixture"`` only).
    """
    if task not in TASKS:
        raise InputError(f"unknown task {task!r}; choose one of {', '.join(map(repr, TASKS))}")
    n_cells = math.prod(int(n) for n in shape)
    per_cell = FIELD_BYTES_PER_CELL + (0.0 if task == "field" else FIGURE_BYTES_PER_CELL)
    estimate = per_cell * n_cells
    if task == "steady":
        direct = direct_memory_estimate(n_cells)
        estimate += direct if direct < 0.5 * available_memory() else ITERATIVE_BYTES_PER_CELL * n_cells
    elif task == "evolve":
        estimate += direct_memory_estimate(n_cells)
    elif task == "lagrangian":
        estimate += LAGRANGIAN_BYTES_PER_CELL * n_cells
    elif task == "mixture":
        k = n_classes
        estimate += (MIXTURE_BYTES_PER_CELL + MIXTURE_BYTES_PER_CELL_AND_CLASS * k) * n_cells
    return float(estimate)


def require_memory(estimate: float, what: str) -> None:
    """Raise :class:`InsufficientMemoryError` unless ``estimate`` bytes fit in the available memory.

    Parameters
    ----------
    estimate : float
        Bytes the task is expected to need at its peak.
    what : str
        The task, for the message (e.g. ``"a steady solve on 3000 × 3000 cells"``).
    """
    available = available_memory()
    if estimate > USABLE_FRACTION * available:
        raise InsufficientMemoryError(
            f"{what} needs about {_amount(estimate)} of memory, but only {_amount(available)} is available; use a coarser grid"
        )


def require_grid_memory(shape: tuple[int, int], task: Task = "steady", *, n_classes: int = 1) -> None:
    """Refuse ``task`` on a grid of ``shape`` cells unless its estimate fits (see :func:`require_memory`)."""
    nx, nz = (int(n) for n in shape)
    label = _TASK_NAMES[task].format(n_classes=n_classes) if task in _TASK_NAMES else task
    require_memory(task_memory_estimate(shape, task, n_classes=n_classes), f"{label} on {nx} × {nz} cells")


_TASK_NAMES = {
    "field": "building the field",
    "steady": "a steady solve",
    "evolve": "a time-stepped run",
    "lagrangian": "marker tracking",
    "mixture": "a mixture solve of {n_classes} size classes",
}


def _amount(count: float) -> str:
    """``count`` bytes as text in GB, or TB from a thousand GB (``an unknown amount`` if infinite)."""
    if not math.isfinite(count):
        return "an unknown amount"
    return f"{count / 1e12:.3g} TB" if count >= 1e12 else f"{count / 1e9:.3g} GB"
