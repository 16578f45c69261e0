"""Where the CPU time of the adapted solves goes (issue 21): each solve of an adapted mixture, and one intruder size.

Run: ``python validation/adaptive_cost.py [--classes 4,16] [--sizes 4.9,3.4] [--model specification]``
(about 3 minutes on 2 shared cores for the defaults). Prints, and writes nothing:

* for log-normal classes (median 1, σ = 0.3 of ln s) on the default field,
  ``steady_mixture(field, classes, resolution="auto")``: the CPU time of the whole call and of each solve
  (pilot, finer and coarser member of each pair; the class solves of the size-map estimate), their Newton,
  GMRES and corrected-iteration steps, and the estimates;
* for each size ``steady_intruder(field, s)`` on the chosen model's 248 × 50 field (``default``, or MODEL.md §7's
  ``specification``: large grains towards lower K, ``SPECIFICATION_PRESSURE``): the least CPU time of three
  calls after a warm one, the sparse LU factorisations by grid, the Picard steps of each level and the moments.

CPU time (``time.process_time``) is the measure: wall time on a shared machine is not a benchmark.
"""

from __future__ import annotations

import argparse
import os
import time

import popbal
import popbal.numerics.sparse_lu as sparse_lu
from popbal.closures import KineticStressSegregation
from popbal.fields.perpetual_avalanche import SPECIFICATION_PRESSURE
from popbal.mixture import size_classes, steady_mixture

MODELS = {
    "default": ({}, KineticStressSegregation("higher")),
    "specification": (SPECIFICATION_PRESSURE, KineticStressSegregation("lower")),
}


def mixture_rows(n_classes: int) -> list[str]:
    """One line for the adapted call with ``n_classes`` classes, and one per solve it made."""
    field = popbal.default_field()
    classes = size_classes(lognormal=(1.0, 0.3), n=n_classes)
    cpu = time.process_time()
    state = steady_mixture(field, classes, resolution="auto")
    cpu = time.process_time() - cpu
    width = max(e.relative_width for e in state.estimates)
    rows = [
        f"{n_classes} classes: {cpu:.1f} s CPU (load {os.getloadavg()[0]:.2f}), grid {state.field.grid.shape}, largest "
        f"estimated width error {width:.2g}, size map {state.info['size_map_estimate']['relative']:.2g}; "
        f"class solves {state.info['class_solves'].get('cpu_time', float('nan')):.1f} s CPU"
    ]
    for level in state.info["levels"]:
        rows.append(
            f"  {level['level']:6s} {level['shape']}: {level['cpu_time']:.2f} s CPU, {level['iterations']} Newton, "
            f"{level['krylov_iterations']} GMRES, {level['picard_steps']} corrected steps, Picard error {level['picard_error']:.1e}"
        )
    return rows


def intruder_rows(model: str, sizes: list[float]) -> list[str]:
    """One line per size: least CPU time of three calls, factorisations by grid, Picard steps per level, moments."""
    pressure, segregation = MODELS[model]
    field = popbal.perpetual_avalanche((248, 50), **pressure)
    original = sparse_lu.OrderedLU.factorize
    rows = []
    for size in sizes:
        popbal.steady_intruder(field, size, segregation=segregation)  # warm (compilation, caches)
        factorised: list[int] = []

        def counted(self, matrix, _factorised=factorised):
            _factorised.append(matrix.shape[0])
            return original(self, matrix)

        times = []
        for _ in range(3):
            factorised.clear()
            sparse_lu.OrderedLU.factorize = counted
            cpu = time.process_time()
            result = popbal.steady_intruder(field, size, segregation=segregation)
            times.append(time.process_time() - cpu)
            sparse_lu.OrderedLU.factorize = original
        steps = ", ".join(f"{level['level']} {level['picard_iterations']}" for level in result.info["levels"][0])
        m = result.moments(0)
        rows.append(
            f"s/s̄ = {size} ({model}): {min(times):.2f} s CPU (of {', '.join(f'{t:.2f}' for t in times)}), "
            f"{len(factorised)} LU of {sorted(set(factorised))} cells, Picard steps {steps}; std {1e3 * m.std_x:.3f} × "
            f"{1e3 * m.std_z:.4f} mm, estimated width error {result.error_estimate.relative_width:.2g}"
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--classes", default="4,16")
    parser.add_argument("--sizes", default="4.9,3.4")
    parser.add_argument("--model", choices=tuple(MODELS), default="specification")
    arguments = parser.parse_args()
    steady_mixture(popbal.perpetual_avalanche((31, 6)), [1.0, 2.0], [0.5, 0.5], estimate_error=False, resolution="field")  # compile
    print(f"{os.cpu_count()} cores, 1-minute load {os.getloadavg()[0]:.2f} at the start")
    for n in (int(v) for v in arguments.classes.split(",") if v):
        print("\n".join(mixture_rows(n)), flush=True)
    print("\n".join(intruder_rows(arguments.model, [float(v) for v in arguments.sizes.split(",") if v])))


if __name__ == "__main__":
    main()
