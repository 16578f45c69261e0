"""What every segregation result shares, intruder or mixture, steady or transient.

:class:`SegregationResult` is the common base of :class:`popbal.IntruderDensity`,
:class:`popbal.IntruderEvolution`, :class:`popbal.MixtureComposition` (with
:class:`popbal.MixtureState` and :class:`popbal.MixtureEvolution`): the same names mean the same
thing on each of them.

=================  ==========================================================================
``field``          the :class:`~popbal.fields.kinematic.KinematicField` solved on
``model``          the :class:`~popbal.closures.SegregationModel` used (stored as ``params``)
``sizes``          ndarray (n,): intruder size ratios s/s̄, or the mixture's class sizes
``grids``          list of n grids: the grid of each size's or class's native result
``estimates``      list of :class:`~popbal.numerics.accuracy.ErrorEstimate`, one per size or
                   class (of the state at ``t_end`` for transient runs), empty if not estimated
``info``           :class:`SolveInfo`: typed solve diagnostics, also read as a mapping
``x``, ``z``       the field's cell centres, m
=================  ==========================================================================

Every result writes its files with :meth:`SegregationResult.write`, which lists them.

The method is one writer path without an upward import: each kind of result describes its
files (:class:`popbal.io.result_files.ResultFiles`: grids and arrays for the VTU files,
figure-drawing functions, the summary) from modules of its own layer or below
(:mod:`popbal.solvers.outputs`, :mod:`popbal.mixture.outputs`, :mod:`popbal.io.intruder_outputs`),
and :func:`popbal.io.result_files.write_result_files`, in the file-format layer below the
results, writes every one atomically, ``summary.json`` last.
"""

from __future__ import annotations

import os
from abc import ABC, abstractmethod
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, fields
from dataclasses import field as dataclass_field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from popbal.io.metadata import run_metadata
from popbal.io.result_files import ResultFiles, write_result_files

if TYPE_CHECKING:
    from popbal.closures import SegregationModel
    from popbal.fields.grid import RectilinearGrid
    from popbal.fields.kinematic import KinematicField
    from popbal.numerics.accuracy import ErrorEstimate


@dataclass(frozen=True)
class SolveInfo(Mapping[str, Any]):
    """Diagnostics of a solve: the entries every solver may report, typed, and the rest in ``extra``.

    It reads as a mapping too: ``info["wall_time"]``, ``info.get("levels")``, ``dict(info)``
    give the typed entries that are set (not None) followed by ``extra``'s.

    Attributes
    ----------
    method : str or None
        Solution method (``"superlu"``, ``"backward Euler"``, ``"pseudo-transient Newton, …"``).
    scheme : str or None
        Face scheme (``"corrected"``, ``"exponential_fitting"``).
    wall_time : float or None
        Wall time of the solve, s.
    iterations : int or None
        Accepted outer iterations (Newton steps of a steady mixture).
    factorisations : int or None
        Sparse LU factorisations.
    residual : float or None
        Relative residual of the returned state (dimensionless).
    extra : dict
        Every other, solver-specific entry (time step, levels, histories, timings, …).
    """

    method: str | None = None
    scheme: str | None = None
    wall_time: float | None = None
    iterations: int | None = None
    factorisations: int | None = None
    residual: float | None = None
    extra: dict[str, Any] = dataclass_field(default_factory=dict)

    TYPED: ClassVar[tuple[str, ...]] = ("method", "scheme", "wall_time", "iterations", "factorisations", "residual")

    @classmethod
    def of(cls, info: SolveInfo | Mapping[str, Any] | None = None, **typed: Any) -> SolveInfo:
        """The record of ``info`` (a record or a mapping of the solver's entries), with ``typed`` entries set.

        Keys named like a typed field fill it; all other keys go to ``extra``
        (the mapping is copied, its values are not). ``typed`` entries that are None are left out.
        """
        entries = dict(info or {})
        entries.update({key: value for key, value in typed.items() if value is not None})
        unknown = set(typed) - set(cls.TYPED)
        if unknown:
            raise TypeError(f"SolveInfo has no typed entries {sorted(unknown)}")
        values = {name: entries.pop(name) for name in cls.TYPED if name in entries}
        return cls(**values, extra=entries)

    def _typed(self) -> dict[str, Any]:
        return {name: getattr(self, name) for name in self.TYPED if getattr(self, name) is not None}

    def __getitem__(self, key: str) -> Any:
        if key in self.TYPED and getattr(self, key) is not None:
            return getattr(self, key)
        return self.extra[key]

    def __contains__(self, key: object) -> bool:
        """Whether ``key`` is listed: a set typed entry or an ``extra`` key (former spellings are not listed)."""
        return key in self.extra or (key in self.TYPED and getattr(self, str(key)) is not None)

    def __iter__(self) -> Iterator[str]:
        typed = self._typed()
        yield from typed
        yield from (key for key in self.extra if key not in typed)

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def as_dict(self) -> dict[str, Any]:
        """The set typed entries and ``extra`` as one plain dict."""
        return dict(self.items())

    def __repr__(self) -> str:
        shown = ", ".join(f"{f.name}={getattr(self, f.name)!r}" for f in fields(self) if f.name in self._typed())
        return f"SolveInfo({shown}{', ' if shown else ''}extra keys {sorted(self.extra)})"


class SegregationResult(ABC):
    """Base of every intruder and mixture result: the names of the table in :mod:`popbal.numerics.results`.

    Subclasses are dataclasses holding ``field``, ``params`` (the model), ``info`` (turned
    into a :class:`SolveInfo` on construction) and ``estimates``, and give ``sizes`` and ``grids``
    as fields or properties. ``params`` keeps the constructors' keyword; :attr:`model` is the name
    to read. Each describes its files (``_files``) and :meth:`write` writes them.
    """

    #: The kinematics solved on.
    field: KinematicField
    #: The segregation model used; read it as :attr:`model`.
    params: SegregationModel
    #: Intruder size ratios s/s̄ or mixture class sizes, shape (n,).
    sizes: np.ndarray
    #: The grid of each size's or class's native result, n of them.
    grids: list[RectilinearGrid]
    #: One estimate per size or class (of the state at ``t_end`` for transient runs); empty if not estimated.
    estimates: list[ErrorEstimate]
    #: Solve diagnostics.
    info: SolveInfo

    @property
    def model(self) -> SegregationModel:
        """The segregation model of the solve (the same object as ``params``)."""
        return self.params

    @property
    def x(self) -> np.ndarray:
        """Cell centres along the belt, m, shape (nx,)."""
        return self.field.x

    @property
    def z(self) -> np.ndarray:
        """Cell centres normal to the belt, m, shape (nz,)."""
        return self.field.z

    def write(
        self,
        folder: str | os.PathLike,
        metadata: Mapping[str, Any] | None = None,
        *,
        title: str | None = None,
        stem: str | None = None,
        extras: Sequence[Mapping[str, Any]] | None = None,
        solution_grids: bool = False,
    ) -> dict[str, Any]:
        """Write the VTU files, figures and ``summary.json`` of the result into ``folder``; returns the summary.

        Each file is written atomically, ``summary.json`` last. The files of each kind of result:

        - :class:`~popbal.IntruderDensity`: ``<stem>_<size>.vtu`` per size, ``<stem>.png`` and
          ``summary.json`` (stem ``steady``); with ``solution_grids=True`` also
          ``<stem>_<size>_solution_grid.vtu``;
        - :class:`~popbal.IntruderEvolution`: the same for its one size (stem ``evolve``);
          :meth:`~popbal.IntruderEvolution.write_runs` writes runs of several sizes together;
        - :class:`~popbal.MixtureState`, :class:`~popbal.MixtureEvolution`,
          :class:`~popbal.MixtureComposition`: ``<stem>.vtu``, ``<stem>_mean_size.png``,
          ``<stem>_d10_d50_d90.png``, ``<stem>_classes.png`` and ``summary.json`` (stem ``mixture``).

        Parameters
        ----------
        folder : path-like
            Output folder, created if missing.
        metadata : mapping, optional
            Run configuration and versions (:func:`popbal.io.metadata.run_metadata`), written
            into the summary and every VTU file; by default an empty configuration and the
            field's provenance.
        title : str, optional
            Figure title prefix; ``"steady state"`` or ``"after <t_end> s"`` by default.
        stem : str, optional
            File-name stem; ``steady``, ``evolve`` or ``mixture`` by default.
        extras : sequence of mapping, optional
            Intruders only: further entries for each size's summary entry and VTU metadata,
            one per size (names of further files written beside them, …).
        solution_grids : bool
            Steady intruders only: also write ``<stem>_<size>_solution_grid.vtu``, each size's
            density on the grid it was solved on.

        Returns
        -------
        dict
            The summary that was written.

        Raises
        ------
        InputTypeError
            If ``extras`` or ``solution_grids`` are given to a result that has no use for them,
            or ``extras`` does not hold one mapping per size.
        """
        files = self._files(self._run_metadata(metadata), title=title, stem=stem, extras=extras, solution_grids=solution_grids)
        return write_result_files(folder, files)

    @abstractmethod
    def _files(
        self,
        metadata: Mapping[str, Any],
        *,
        title: str | None,
        stem: str | None,
        extras: Sequence[Mapping[str, Any]] | None,
        solution_grids: bool,
    ) -> ResultFiles:
        """The files :meth:`write` writes (``title`` and ``stem`` None: the defaults of the kind of result)."""

    def _run_metadata(self, metadata: Mapping[str, Any] | None) -> dict[str, Any]:
        """``metadata`` as a dict, or an empty configuration with the field's provenance."""
        return dict(metadata) if metadata is not None else run_metadata({}, self.field.metadata)
