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

import popbal.dem.field as dem_field_module
from popbal.dem import load_run
from popbal.fields.perpetual_avalanche import perpetual_avalanche
from popbal.io.atomic import write_text_atomic

HERE = Path(__file__).resolve().parent
RESULTS = HERE.parent / "results"
#: Field runs (missing ones are skipped): the disk belt, the first GT2 run, the tuning runs, the GT2 intruder run.
RUNS = ("field", "gt2_field", "gt2_roll", "gt2_tune2", "gt2_tune3", "gt2_s4.9")


def dem_field(run, **options):
    """:func:`popbal.dem.field.dem_field` with the coverage clipped to 1 where it becomes the solid fraction.

    A cell centre inside the overlap of two touching disks is sampled by both
    (:mod:`popbal.dem.sampling`), so the coverage of a cell pressed hard against
    a wall can exceed 1 slightly (1.007 in one corner cell of ``gt2_field``),
    which :class:`popbal.fields.KinematicField` refuses as a solid fraction.
    """
    original = dem_field_module._field

    def clipped(run_, stats, mask, coverage, metadata=None):
        return original(run_, stats, mask, np.minimum(coverage, 1.0), metadata)

    dem_field_module._field = clipped
    try:
        return dem_field_module.dem_field(run, **options)
    finally:
        dem_field_module._field = original


def middle_profile(field, values: np.ndarray) -> np.ndarray:
    """Mean of cell values over the bed cells of the middle 60 % of the cell, per row (NaN where none)."""
    nx = field.shape[0]
    middle = slice(int(0.2 * nx), int(0.8 * nx))
    mask = field.mask[middle]
    cells = np.where(mask, values[middle], 0.0)
    count = mask.sum(axis=0)
    return np.divide(cells.sum(axis=0), count, out=np.full(field.shape[1], np.nan), where=count > 0)


def profile_shape(z: np.ndarray, profile: np.ndarray, lower: float = 0.05) -> dict[str, float]:
    """Lowest-row value, minimum and its height, highest finite row, and the slope over ``z ≤ lower`` of a profile."""
    good = np.isfinite(profile)
    zg, pg = z[good], profile[good]
    k = int(np.argmin(pg))
    low = zg <= lower
    return {
        "lowest": float(pg[0]),
        "minimum": float(pg[k]),
        "minimum_z": float(zg[k]),
        "top": float(pg[-1]),
        "top_z": float(zg[-1]),
        "lower_slope": float(np.polyfit(zg[low], pg[low], 1)[0]),
    }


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
        cell = run.provenance["cell"]
        rows[name] = {
            "belt": cell.get("belt", "disks"),
            "tilt": cell["tilt"],
            "belt_friction": cell.get("belt_friction") or cell["friction"],
            "belt_rolling_friction": cell.get("belt_rolling_friction") or cell["rolling_friction"],
            "intruders": cell["intruders"],
            "seed": cell["seed"],
            "duration": run.provenance["duration"],
            "spin_up": run.provenance["spin_up"],
            "wall_time": run.provenance["wall_time"],
            "surface_tilt": summary["surface_tilt_degrees"],
            "belt_slip": summary["belt_slip"],
            "median_inertial_number": summary["median_inertial_number"],
            "mean_fill_depth": summary["mean_fill_depth"],
            "kinetic_pressure": middle_profile(field, field.kinetic_pressure).tolist(),
            "velocity": middle_profile(field, field.cell_velocity[0]).tolist(),
            "halves": [report.halves.kinetic_pressure, report.halves.expected_kinetic_pressure],
        }
    if heights is None:
        raise FileNotFoundError("no field runs in validation/dem/runs/")
    analytic = perpetual_avalanche((124, 25))
    a_heights = analytic.grid.z
    analytic_p = middle_profile(analytic, analytic.kinetic_pressure)
    record = {"runs": rows, "analytic": {"z": a_heights.tolist(), "kinetic_pressure": analytic_p.tolist()}, "z": heights.tolist()}
    lines = [
        "# The cell with a GT2-like belt",
        "",
        "Written by `python validation/dem/gt2.py`. Kinetic pressure p_k = tr K / 2 and ū_x averaged over the "
        "bed cells of the middle 60 % of the cell, per height; the analytic default field's p_k on its own "
        "4 mm cells (`popbal.perpetual_avalanche((124, 25))`).",
        "",
        "| run | belt | cell tilt (°) | belt μ, μ_r | intruders | seed | spin-up + sampled (s) | wall (s) | surface tilt vs base (°) | belt slip | median I | fill depth (mm) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, row in rows.items():
        intruders = ", ".join(f"{item['size_ratio']:g} × {item['count']}" for item in row["intruders"]) or "–"
        lines.append(
            f"| {name} | {row['belt']} | {row['tilt']:.1f} | {row['belt_friction']:g}, {row['belt_rolling_friction']:g} | "
            f"{intruders} | {row['seed']} | {row['spin_up']:.0f} + {row['duration']:.0f} | {row['wall_time']:.0f} | "
            f"{row['surface_tilt']:+.1f} | {row['belt_slip']:.2f} | {row['median_inertial_number']:.3f} | {row['mean_fill_depth'] * 1e3:.0f} |"
        )
    lines += [
        "",
        "Shape of p_k (middle 60 %): the lowest row, the minimum and its height, the highest bed row; "
        "the slope of a straight line through p_k over the lowest 50 mm; the relative L2 difference of p "
        "between the halves of the run over the bed (and that expected from the standard errors).",
        "",
        "| run | p_k lowest row | min p_k (z mm) | p_k top row (z mm) | lowest / min | slope 0–50 mm (1e-3 m²/s² per 10 mm) | halves Δp (expected) |",
        "|---|---|---|---|---|---|---|",
    ]
    profiles = {name: np.asarray(row["kinetic_pressure"]) for name, row in rows.items()}
    profiles["analytic"] = np.interp(heights, a_heights, analytic_p, right=np.nan)
    for name, profile in profiles.items():
        shape = profile_shape(heights, profile)
        rows.get(name, record["analytic"])["shape"] = shape
        halves = f"{rows[name]['halves'][0]:.1%} ({rows[name]['halves'][1]:.1%})" if name in rows else "–"
        lines.append(
            f"| {name} | {shape['lowest'] * 1e3:.2f} | {shape['minimum'] * 1e3:.2f} ({shape['minimum_z'] * 1e3:.0f}) | "
            f"{shape['top'] * 1e3:.2f} ({shape['top_z'] * 1e3:.0f}) | {shape['lowest'] / shape['minimum']:.2f} | "
            f"{shape['lower_slope'] * 1e3 * 1e-2:+.2f} | {halves} |"
        )
    write_text_atomic(RESULTS / "dem_gt2.json", json.dumps(record, indent=2) + "\n")
    for title, key in (("p_k (1e-3 m²/s²)", "kinetic_pressure"), ("ū_x (m/s)", "velocity")):
        lines += ["", f"{title} per height (middle 60 %):", "",
                  "| z (mm) | " + " | ".join(rows) + (" | analytic |" if key == "kinetic_pressure" else " |"),
                  "|---|" + "---|" * (len(rows) + (key == "kinetic_pressure"))]
        for j in range(0, heights.size, 2):
            if key == "kinetic_pressure":
                cells = " | ".join(f"{rows[n][key][j] * 1e3:.2f}" for n in rows) + f" | {profiles['analytic'][j] * 1e3:.2f}"
            else:
                cells = " | ".join(f"{rows[n][key][j]:+.3f}" for n in rows)
            lines.append(f"| {heights[j] * 1e3:.0f} | {cells} |")
    write_text_atomic(RESULTS / "dem_gt2.md", "\n".join(lines) + "\n")
    print(f"wrote {RESULTS / 'dem_gt2.md'}")


if __name__ == "__main__":
    main()
