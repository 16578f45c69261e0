"""Benchmark of the direct steady solve (issue 2): wall time and peak memory per size.

Run: ``python validation/bench_core.py``. Prints one line per case; target ≤ 0.4 s per
size warm at 496 × 100 on 2 cores. "Warm" means after a first solve on the same field
(numba/JIT-free path, but the ordering and size-independent face data are cached).
"""

from __future__ import annotations

import multiprocessing
import os
import resource
import time

from popbal import perpetual_avalanche, steady_intruder

PAPER_SIZES = [4.9, 3.4, 2.1, 1.6, 1.2]


def measure(shape: tuple[int, int], sizes: list[float]) -> tuple[float, float, float]:
    """Return (cold wall time, warm wall time per size, peak resident memory in MB).

    Runs in a fresh process so that the peak resident set size belongs to this case
    alone (it includes the interpreter and imports, about 150 MB).
    """
    field = perpetual_avalanche(shape)
    start = time.perf_counter()
    steady_intruder(field, sizes[0])
    cold = time.perf_counter() - start
    start = time.perf_counter()
    result = steady_intruder(field, sizes)
    warm = (time.perf_counter() - start) / len(sizes)
    if result.residual.max() > 1e-13:
        raise RuntimeError(f"residual {result.residual.max():.1e} too large")
    return cold, warm, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> None:
    print(f"cores: {os.cpu_count()}")
    print(f"{'case':<30} {'cold (s)':>9} {'warm/size (s)':>14} {'peak RSS (MB)':>14}")
    context = multiprocessing.get_context("spawn")
    for shape, sizes in (((248, 50), [3.4]), ((496, 100), [3.4]), ((496, 100), PAPER_SIZES)):
        with context.Pool(1) as pool:
            cold, warm, peak = pool.apply(measure, (shape, sizes))
        label = f"{shape[0]}x{shape[1]}, {len(sizes)} size(s)"
        print(f"{label:<30} {cold:>9.3f} {warm:>14.3f} {peak:>14.0f}")
    print("target: warm ≤ 0.4 s per size at 496x100")


if __name__ == "__main__":
    main()
