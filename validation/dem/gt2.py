"""The cell with a GT2-like belt against the cell with grain-sized belt disks and the analytic field (issue 12, item 4).

    python validation/dem/run_cell.py gt2_field --belt gt2 --duration 40 --spin-up 20 --seed 1
    python validation/dem/gt2.py

Writes ``validation/results/dem_gt2.{md,json}``: for each field run (``field``:
grain-sized disks; ``gt2_field``: 2 mm teeth) the checks of
:class:`popbal.dem.field.DEMFieldReport` (surface tilt against the base, belt
slip, inertial number) and the kinetic-pressure profile p_k(z) = tr K / 2
averaged over the middle 60 % of the cell, beside the analytic default field's
(``popbal.perpetual_avalanche``) on the same heights.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from popbal.dem import load_run
from popbal.dem.field import dem_field
from popbal.fields.perpetual_avalanche import perpetual_avalanche
from popbal.io.atomic import write_text_atomic

HERE = Path(__file__).resolve().parent
RESULTS = HERE.parent / "results"
RUNS = ("field", "gt2_field")


def middle_profile(field, values: np.ndarray) -> np.ndarray:
    """Mean of cell values over the bed cells of the middle 60 % of the cell, per row (NaN where none)."""
    nx = field.shape[0]
    middle = slice(int(0.2 * nx), int(0.8 * nx))
    mask = field.mask[middle]
    cells = np.where(mask, values[middle], 0.0)
    count = mask.sum(axis=0)
    return np.divide(cells.sum(axis=0), count, out=np.full(field.shape[1], np.nan), where=count > 0)


def main() -> None:
    rows = {}
    heights = None
    for name in RUNS:
        path = HERE / "runs" / f"{name}.npz"
        if not path.is_file():
            continue
        run = load_run(path)
        field, report = dem_field(run)
        summary = report.summary(run.provenance["cell"]["diameter"])
        heights = field.grid.z
        rows[name] = {
            "belt": run.provenance["cell"].get("belt", "disks"),
            "duration": run.provenance["duration"],
            "spin_up": run.provenance["spin_up"],
            "wall_time": run.provenance["wall_time"],
            "surface_tilt": summary["surface_tilt_degrees"],
            "belt_slip": summary["belt_slip"],
            "median_inertial_number": summary["median_inertial_number"],
            "mean_fill_depth": summary["mean_fill_depth"],
            "kinetic_pressure": middle_profile(field, field.kinetic_pressure).tolist(),
            "velocity": middle_profile(field, field.cell_velocity[0]).tolist(),
        }
    if heights is None:
        raise FileNotFoundError("no field runs in validation/dem/runs/")
    analytic = perpetual_avalanche((124, 25))
    a_heights = analytic.grid.z
    analytic_p = middle_profile(analytic, analytic.kinetic_pressure)
    record = {"runs": rows, "analytic": {"z": a_heights.tolist(), "kinetic_pressure": analytic_p.tolist()}, "z": heights.tolist()}
    write_text_atomic(RESULTS / "dem_gt2.json", json.dumps(record, indent=2) + "\n")
    lines = [
        "# The cell with a GT2-like belt",
        "",
        "Written by `python validation/dem/gt2.py`. Kinetic pressure p_k = tr K / 2 and ū_x averaged over the "
        "bed cells of the middle 60 % of the cell, per height; the analytic default field's p_k on its own "
        "4 mm cells (`popbal.perpetual_avalanche((124, 25))`).",
        "",
        "| run | belt | spin-up + sampled (s) | wall (s) | surface tilt vs base (°) | belt slip | median I | fill depth (mm) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, row in rows.items():
        lines.append(
            f"| {name} | {row['belt']} | {row['spin_up']:.0f} + {row['duration']:.0f} | {row['wall_time']:.0f} | "
            f"{row['surface_tilt']:+.1f} | {row['belt_slip']:.2f} | {row['median_inertial_number']:.3f} | {row['mean_fill_depth'] * 1e3:.0f} |"
        )
    lines += ["", "| z (mm) | " + " | ".join(f"p_k {name} (1e-3 m²/s²) | ū_x {name} (m/s)" for name in rows) + " | p_k analytic |",
              "|---|" + "---|---|" * len(rows) + "---|"]
    for j in range(0, heights.size, 2):
        analytic_value = np.interp(heights[j], a_heights, analytic_p, right=np.nan)
        cells = " | ".join(f"{rows[n]['kinetic_pressure'][j] * 1e3:.2f} | {rows[n]['velocity'][j]:+.3f}" for n in rows)
        lines.append(f"| {heights[j] * 1e3:.0f} | {cells} | {analytic_value * 1e3:.2f} |")
    write_text_atomic(RESULTS / "dem_gt2.md", "\n".join(lines) + "\n")
    print(f"wrote {RESULTS / 'dem_gt2.md'}")


if __name__ == "__main__":
    main()
