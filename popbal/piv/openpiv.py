"""OpenPIV text output: ``# x y u v flags mask`` header, then six tab-separated columns.

This is what ``openpiv.tools.save`` writes, to ``.txt`` files or, as in the
OpenPIV tutorials, ``.vec`` files. ``flags`` is 0 for a valid vector,
1 for one rejected by validation and 2 for one interpolated in its place;
``mask`` is 1 inside the image mask (where OpenPIV fills u = v = 0). Only
vectors with both zero, and finite u and v, are valid.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from popbal.piv.detect import require_text_format
from popbal.piv.frames import MASKED, VALID, Frame, guess_delimiter, parse_table, read_lines

#: File-name patterns of OpenPIV outputs in a directory.
PATTERNS = ("*.txt", "*.vec")

COLUMNS = ("x", "y", "u", "v", "flags", "mask")


def read_frames(path: str | os.PathLike) -> Iterator[Frame]:
    """The single frame of an OpenPIV text file.

    Parameters
    ----------
    path : path-like
        A file written by ``openpiv.tools.save`` (comment lines start with ``#``).

    Yields
    ------
    Frame
        Positions and velocities in the file's units (OpenPIV writes px and
        px/s before scaling, m and m/s after ``openpiv.scaling.uniform``).

    Raises
    ------
    PIVFormatError
        If the header is PIVlab's, or a row does not have the six columns.
    """
    path = Path(path)
    lines = read_lines(path)
    require_text_format(path, lines, "openpiv")
    n_header = next((k for k, line in enumerate(lines) if not line.lstrip().startswith("#")), len(lines))
    data = lines[n_header:]
    first_row = next((line for line in data if line.strip()), "")
    table, line_numbers = parse_table(path, data, n_header + 1, COLUMNS, guess_delimiter(first_row))
    x, y, u, v, flags, mask = table.T
    valid = np.isfinite(u) & np.isfinite(v) & (flags == 0) & (mask == 0)
    yield Frame(path, x, y, u, v, valid, lines=line_numbers)


def write_frame(
    path: str | os.PathLike,
    x: np.ndarray,
    y: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    status: np.ndarray,
) -> Path:
    """Write one frame as ``openpiv.tools.save`` does (tab-separated, ``%.6e``).

    Parameters
    ----------
    path : path-like
    x, y, u, v : ndarray, shape (n,)
        Positions and velocities in the units the file should carry.
    status : ndarray of int, shape (n,)
        0 masked (written as mask = 1, u = v = 0), 1 valid, 2 rejected (flags = 1).
    """
    path = Path(path)
    masked = status == MASKED
    flags = ((status != VALID) & ~masked).astype(int)
    table = np.column_stack((x, y, np.where(masked, 0.0, u), np.where(masked, 0.0, v), flags, masked.astype(int)))
    np.savetxt(path, table, fmt="%.6e", delimiter="\t", header="\t".join(COLUMNS))
    return path
