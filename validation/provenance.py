"""The provenance record every result file of ``validation/results/`` carries (issue 20, part 5).

A JSON result gets it as its ``"provenance"`` entry, a Markdown result ends with
:func:`provenance_line`::

    from provenance import provenance, with_provenance_line

    record["provenance"] = provenance(__file__)
    text = with_provenance_line(text, record["provenance"])

Timing scripts also take the machine's conditions from the same ``--conditions`` argument
(:func:`add_conditions_argument`).

Scripts in ``validation/dem/`` put ``validation/`` on ``sys.path`` first (they run as
``python validation/dem/NAME.py``, with ``validation/dem`` as the first path entry).
"""

from __future__ import annotations

import argparse
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

#: The repository root (the parent of ``validation/``).
ROOT = Path(__file__).resolve().parent.parent


def _relative(script: str | Path) -> str:
    """``script`` relative to the repository root, with forward slashes (as given if outside it)."""
    path = Path(script).resolve()
    try:
        return path.relative_to(ROOT).as_posix()
    except ValueError:
        return path.as_posix()


def provenance(script: str | Path) -> dict[str, Any]:
    """Who wrote a result file: popbal's version, the source commit, the time, the script and its command line.

    Parameters
    ----------
    script
        The writing script, normally its ``__file__``.

    Returns
    -------
    dict
        ``{"popbal": version, "commit": commit or None, "created": ISO 8601 time (UTC),
        "script": "validation/...py", "command": [argv...]}``; ``commit`` ends in ``+dirty``
        when the tree had uncommitted changes (:func:`popbal.io.metadata.source_commit`).
    """
    import popbal
    from popbal.io.metadata import source_commit

    return {
        "popbal": popbal.__version__,
        "commit": source_commit(),
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "script": _relative(script),
        "command": list(sys.argv),
    }


def provenance_line(record: dict[str, Any]) -> str:
    """One Markdown line stating ``record`` (a :func:`provenance` record), for the end of a report.

    Parameters
    ----------
    record
        A :func:`provenance` record.

    Returns
    -------
    str
        ``"*Written by `validation/x.py` (`python validation/x.py --flag`), popbal 0.1.0, commit abc123, 2025-01-01T00:00:00+00:00.*"``
    """
    command = " ".join(["python", *record["command"]]) if record.get("command") else f"python {record['script']}"
    commit = record.get("commit") or "unknown (not a git checkout)"
    return f"*Written by `{record['script']}` (`{command}`), popbal {record['popbal']}, commit {commit}, {record['created']}.*"


def with_provenance_line(text: str, record: dict[str, Any]) -> str:
    """``text`` (a Markdown report) followed by a blank line and :func:`provenance_line`, ending in a newline.

    Parameters
    ----------
    text
        The report, unchanged above the footer.
    record
        A :func:`provenance` record.

    Returns
    -------
    str
        The report with the footer.
    """
    return text.rstrip("\n") + "\n\n" + provenance_line(record) + "\n"


def add_conditions_argument(parser: argparse.ArgumentParser) -> None:
    """``--conditions TEXT``: what else ran on the machine (a DEM run, paused or not), for a report's header."""
    parser.add_argument("--conditions", default="", help="what else ran on the machine, for the report's header")
