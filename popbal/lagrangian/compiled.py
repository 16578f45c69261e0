"""numba settings shared by the marker kernels.

``helper`` functions are inlined into the kernels that call them; ``kernel``
and ``parallel_kernel`` are the entry points called from Python. All use FMA
contraction and numpy's division semantics (no Python ``ZeroDivisionError``
checks in the inner loops), keep IEEE NaN/inf semantics, and are cached on disk.
"""

from __future__ import annotations

import numba

#: LLVM fast-math flags: contraction to FMA, reciprocal, sign of zero; not nnan/ninf.
FASTMATH = {"contract", "arcp", "nsz"}

_OPTIONS = dict(cache=True, error_model="numpy", fastmath=FASTMATH)

helper = numba.njit(inline="always", **_OPTIONS)
kernel = numba.njit(**_OPTIONS)
parallel_kernel = numba.njit(parallel=True, **_OPTIONS)
