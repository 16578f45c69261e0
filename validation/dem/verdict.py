"""The verdict on the segregation laws over every DEM geometry (issue 19, parts 5 and 6).

Reads the fits and cross-predictions of the stored geometries (the disk-belt cell, the GT2 cell and
the chute: ``validation/results/closure_fits.json``, written by ``out_of_sample.py``) and the
out-of-sample predictions of every reduced campaign run (``dem_campaign_predict_RUN.json``, written by
``campaign_predict.py RUN`` with those fits) and of every mixture run (``dem_mixture_RUN.json``,
``campaign_mixture.py RUN``), and writes ``validation/results/closure_out_of_sample.{json,md}``:
one table of every law, fitted on each geometry, predicting every other, with its interval.

Seeds of one campaign geometry are pooled, the intruder runs and the mixture runs alike (a mixture
run's geometry is the letter of its name before ``_seed``: ``e_seed1``, ``e_seed2`` are seeds of e):
the value is the mean over the runs, and replicate j of the pool is the mean over the runs of their
replicate j (the runs are resampled independently), whose lower and upper hull ends give the pooled
interval (the hull over each law's coefficient interval, ``campaign_predict.py``,
``campaign_mixture.py``). The headline metric of a geometry is the KL divergence of its histograms
(cells, campaign), the RMS error of the rise velocities (chute), or the L1 distance of the steady
large-grain fraction profile (mixture).

Criterion (issue 19, part 6): a law predicts a geometry *clearly better* when the interval of its best
out-of-sample prediction there lies wholly below the interval of every other law's best out-of-sample
prediction and below no segregation's. It *beats no segregation* when its interval lies wholly below
no segregation's. If one law is clearly better in every geometry it predicts, it becomes the default;
otherwise the default stays and the report says where each law holds.

Run: ``python validation/dem/verdict.py`` (seconds; no solve).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # validation/: the shared provenance record
from provenance import provenance, with_provenance_line  # noqa: E402

from popbal.errors import InputError  # noqa: E402
from popbal.io.atomic import write_text_atomic  # noqa: E402

RESULTS = Path(__file__).resolve().parents[1] / "results"
FITS = RESULTS / "closure_fits.json"
NONE = "none (uniform density)"
#: The geometries in the table's order, with each one's headline metric (the start of its name).
HEADLINE = {
    "disk-belt cell": "KL",
    "GT2 cell": "KL",
    "chute": "rise",
    "gravity-free shear": "KL",
    "sheared gravity layer": "KL",
    "controlled-shear gravity layer": "KL",
    "controlled-shear gravity layer at 4 N/m": "KL",
    "controlled-shear gravity layer, walls at 2.7 m/s": "KL",
    "tilted chute": "KL",
    "tilted chute at 20°": "KL",
    "sheared gravity layer, bidisperse mixture": "steady φ_large profile",
}
GRAVITY_FREE = "gravity-free shear"
#: Laws driven by gravity alone: they predict no segregation without it.
GRAVITY_LAWS = ("shear_gravity", "pressure_gravity", "buoyancy")
#: The paper's law: the default stays unless another law is clearly better everywhere.
DEFAULT_LAW = "kinetic_stress_towards_higher"
#: Magnitude of a driver correlation above which two drivers are called collinear (issue 19, part 4).
COLLINEAR = 0.7


def separation_line(correlations: dict[str, float]) -> str:
    """What the runs' kinetic-pressure–shear-rate correlations say about telling those two drivers apart."""
    collinear = {run: r for run, r in correlations.items() if abs(r) > COLLINEAR}
    separating = {run: r for run, r in correlations.items() if abs(r) <= COLLINEAR}

    def listed(runs: dict[str, float]) -> str:
        return ", ".join(f"{v:+.2f} ({k})" for k, v in runs.items())

    aligned = {run: r for run, r in collinear.items() if r > 0}
    opposed = {run: r for run, r in collinear.items() if r < 0}
    parts = []
    if aligned:
        parts.append(
            f"in {', '.join(aligned)} the kinetic pressure and the shear rate correlate at r = {listed(aligned)}, so these runs "
            "cannot tell a law towards higher K from one towards higher shear rate"
        )
    if opposed:
        parts.append(
            f"in {', '.join(opposed)} they anti-correlate at r = {listed(opposed)}: the two laws point opposite ways there, so "
            "these runs tell them apart by direction (though a regression on both drivers would still be ill-conditioned)"
        )
    if separating:
        parts.append(
            f"in {', '.join(separating)} they correlate at r = {listed(separating)} (|r| ≤ {COLLINEAR:g}), so these runs "
            "can tell them apart"
        )
    return (
        "- Separating the kinetic stress from the shear rate (correlation of the two profiles over each run's column): "
        + "; ".join(parts)
        + ". One geometry's seeds alone do not judge a law, and the gravity-free runs separate gravity from both drivers."
    )


def mixture_runs() -> list[dict[str, Any]]:
    """Every stored mixture-run prediction (``campaign_mixture.py``), in the order of the run names.

    Raises
    ------
    popbal.errors.InputError
        A file whose predictions carry no ``replicate_hull`` (written before the seeds were pooled).
    """
    runs = []
    for path in sorted(RESULTS.glob("dem_mixture_*.json")):
        run = json.loads(path.read_text(encoding="utf-8"))
        if any("replicate_hull" not in p for p in run["predictions_out_of_sample"]):
            raise InputError(
                f"{path}: its predictions carry no replicate_hull, which the verdict needs to pool the mixture seeds "
                f"(the file predates the pooling); rerun python validation/dem/campaign_mixture.py {run['run']}"
            )
        runs.append(run)
    return runs


def geometry_of(run: str) -> str:
    """The campaign geometry of a run name: the letter before ``_seed``.

    >>> geometry_of("e_seed2")
    'e'
    """
    return run.split("_seed", 1)[0]


def mixture_predictions(mixtures: list[dict[str, Any]]) -> tuple[list[dict[str, Any]], list[str]]:
    """The mixture predictions pooled over the seeds of each geometry, and the laws the mixture solver did not resolve.

    Returns the pooled predictions with a value (:func:`pooled` over the runs of one geometry), and
    for each law/coefficient pair whose pooled headline value is NaN, the runs that did not resolve it.
    """
    geometries: dict[str, list[dict[str, Any]]] = {}
    for run in mixtures:
        geometries.setdefault(geometry_of(run["run"]), []).append(run)
    resolved, unresolved = [], []
    for runs in geometries.values():
        for p in pooled(runs):
            if math.isfinite(p["value"]):
                resolved.append(p)
            elif p["metric"].startswith(HEADLINE[p["predicted"]]):
                failed = [
                    run["run"]
                    for run in runs
                    for q in run["predictions_out_of_sample"]
                    if (q["closure"], q["fitted_on"], q["metric"]) == (p["closure"], p["fitted_on"], p["metric"])
                    and not math.isfinite(q["value"])
                ]
                unresolved.append(f"{p['closure']} fitted on the {p['fitted_on']} ({', '.join(failed)})")
    return resolved, unresolved


def campaign_runs() -> list[dict[str, Any]]:
    """Every stored campaign prediction, in the order of the run names."""
    return [json.loads(path.read_text(encoding="utf-8")) for path in sorted(RESULTS.glob("dem_campaign_predict_*.json"))]


def pooled(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The predictions of ``runs`` pooled over the seeds of each geometry (see the module docstring).

    A NaN value or hull end (a law a run did not resolve) stays NaN in the pool.
    """
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for run in runs:
        for p in run["predictions_out_of_sample"]:
            groups.setdefault((p["closure"], p["fitted_on"], p["predicted"], p["metric"]), []).append(p)
    out = []
    for (closure, source, predicted, metric), members in groups.items():
        low = np.mean([m["replicate_hull"][0] for m in members], axis=0)
        high = np.mean([m["replicate_hull"][1] for m in members], axis=0)
        out.append(
            {
                "closure": closure,
                "fitted_on": source,
                "predicted": predicted,
                "in_sample": False,
                "coefficients": members[0]["coefficients"],
                "metric": metric,
                "value": float(np.mean([m["value"] for m in members])),
                "interval": [float(np.percentile(low, 2.5)), float(np.percentile(high, 97.5))],
                "runs": [m["run"] for m in members],
            }
        )
    return out


def implied_no_segregation(fits: dict[str, Any], campaign: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Campaign predictions of the fits that predict no segregation there, as no segregation's own values.

    Two kinds: a fit on the no-segregation bound (c → ∞, B = 0: ``no_segregation`` in
    ``closure_fits.json``), and a gravity law (shear–gravity, TAG) in the gravity-free shear, which
    has no gravity to drive it.
    """
    stored = {(p["closure"], p["fitted_on"], p["predicted"]) for p in campaign}
    fitted = {(p["closure"], p["fitted_on"]): p["no_segregation"] for p in fits["predictions"] if p["closure"] != NONE}
    out = []
    for none in (p for p in campaign if p["closure"] == NONE):
        for (closure, source), on_bound in fitted.items():
            gravity_only = none["predicted"] == GRAVITY_FREE and closure in GRAVITY_LAWS
            if (closure, source, none["predicted"]) not in stored and (on_bound or gravity_only):
                out.append({**none, "closure": closure, "fitted_on": source, "no_segregation": True})
    return out


def headline(predictions: list[dict[str, Any]], geometry: str) -> list[dict[str, Any]]:
    """The predictions of ``geometry`` in its headline metric."""
    return [p for p in predictions if p["predicted"] == geometry and p["metric"].startswith(HEADLINE[geometry])]


def reduces_to(prediction: dict[str, Any]) -> str | None:
    """The single law (or no segregation) a sum's prediction amounts to, where one of its terms is absent.

    A sum ``buoyancy+X`` loses its buoyancy term where its B is 0 or in the gravity-free shear (no
    gravity to drive it), and its second term where that coefficient is 0. What remains is judged as
    that law, not as a competitor of its own: ``kinetic_stress_towards_higher`` or ``…_lower`` (by the
    sign of β_K), ``buoyancy``, or no segregation. The kinematic term alone is no law of the set, so a
    sum reduced to it stays in. Returns None for a law that is no sum or does not reduce.
    """
    closure = prediction["closure"]
    if "+" not in closure or len(prediction.get("coefficients") or []) != 2:
        return None
    B, other = prediction["coefficients"]
    second = closure.split("+", 1)[1]
    buoyancy = B > 0 and prediction["predicted"] != GRAVITY_FREE
    if other == 0:
        return "buoyancy" if buoyancy else NONE
    if buoyancy:
        return None
    if second == "kinetic_stress":
        return "kinetic_stress_towards_higher" if other > 0 else "kinetic_stress_towards_lower"
    return None


def judge(predictions: list[dict[str, Any]], geometry: str) -> dict[str, Any] | None:
    """Each law's best out-of-sample prediction of ``geometry``, the best law, and whether it is clearly better."""
    rows = [p for p in headline(predictions, geometry) if p["interval"] is not None and math.isfinite(p["value"])]
    none = next((p for p in rows if p["closure"] == NONE), None)
    laws: dict[str, dict[str, Any]] = {}
    for p in rows:
        if p["closure"] == NONE or p["in_sample"] or p.get("no_segregation") or reduces_to(p):
            continue  # a fit on the no-segregation bound predicts what no segregation does; a reduced sum, its term's law
        if p["closure"] not in laws or p["value"] < laws[p["closure"]]["value"]:
            laws[p["closure"]] = p
    if not laws or none is None:
        return None
    best = min(laws.values(), key=lambda p: p["value"])
    others = [p for law, p in laws.items() if law != best["closure"]] + [none]
    return {
        "geometry": geometry,
        "metric": best["metric"],
        "no_segregation": {"value": none["value"], "interval": none["interval"]},
        "best": {key: best[key] for key in ("closure", "fitted_on", "value", "interval")},
        "clearly_better": all(best["interval"][1] < p["interval"][0] for p in others),
        "beat_no_segregation": sorted(law for law, p in laws.items() if p["interval"][1] < none["interval"][0]),
        "worse_than_no_segregation": sorted(law for law, p in laws.items() if p["interval"][0] > none["interval"][1]),
        "best_per_law": {law: {key: p[key] for key in ("fitted_on", "value", "interval")} for law, p in laws.items()},
    }


def _cell(p: dict[str, Any] | None, fmt: str) -> str:
    """A table cell: value [interval], in italics when in sample, ``–`` when not predicted."""
    if p is None:
        return "–"
    interval = p["interval"]
    text = f"{p['value']:{fmt}}" + (f" [{interval[0]:{fmt}}, {interval[1]:{fmt}}]" if interval else "")
    return f"*{text}*" if p["in_sample"] else text


def table(predictions: list[dict[str, Any]], geometries: list[str]) -> list[str]:
    """The verdict table: one row per law and fitting geometry, one column per predicted geometry."""
    formats = {"KL": ".3g", "rise": ".1f", "steady φ_large profile": ".3g"}
    pairs = list(dict.fromkeys((p["closure"], p["fitted_on"]) for p in predictions if p["closure"] != NONE))
    pairs.append((NONE, None))
    lines = [
        "| closure | fitted on | "
        + " | ".join(f"{g}: {HEADLINE[g]}" + (" (mm/s)" if HEADLINE[g] == "rise" else "") for g in geometries)
        + " |",
        "|---|---|" + "---|" * len(geometries),
    ]
    for closure, source in pairs:
        cells = []
        for g in geometries:
            found = [p for p in headline(predictions, g) if p["closure"] == closure and p["fitted_on"] == source]
            cells.append(_cell(found[0] if found else None, formats[HEADLINE[g]]))
        lines.append(f"| {closure} | {source or '–'} | " + " | ".join(cells) + " |")
    return lines


def where_each_holds(judgements: list[dict[str, Any]]) -> list[str]:
    """One sentence per law: the geometries it predicts beyond no segregation, and those where it does worse."""
    laws = sorted({law for j in judgements for law in j["best_per_law"]})
    lines = []
    for law in laws:
        better = [j["geometry"] for j in judgements if law in j["beat_no_segregation"]]
        worse = [j["geometry"] for j in judgements if law in j["worse_than_no_segregation"]]
        judged = [j["geometry"] for j in judgements if law in j["best_per_law"]]
        lines.append(
            f"- **{law}** (a fit off the no-segregation bound predicts {len(judged)} of {len(judgements)} geometries out of sample): beats no segregation beyond the intervals in "
            + ("; ".join(better) if better else "no geometry")
            + ". Worse than no segregation beyond them in "
            + ("; ".join(worse) if worse else "no geometry")
            + "."
        )
    return lines


def main() -> None:
    start = time.perf_counter()
    fits = json.loads(FITS.read_text(encoding="utf-8"))
    runs = campaign_runs()
    campaign = pooled(runs)
    mixtures = mixture_runs()
    mixture, unresolved = mixture_predictions(mixtures)
    predictions = list(fits["predictions"]) + campaign + implied_no_segregation(fits, campaign) + mixture
    geometries = [g for g in HEADLINE if headline(predictions, g)]
    judgements = [j for j in (judge(predictions, g) for g in geometries) if j is not None]
    winners = {j["best"]["closure"] for j in judgements if j["clearly_better"]}
    everywhere = [law for law in winners if all(j["clearly_better"] and j["best"]["closure"] == law for j in judgements)]
    default = everywhere[0] if everywhere else DEFAULT_LAW
    seeds: dict[str, list[str]] = {}
    for run in runs + mixtures:
        seeds.setdefault(run["predictions_out_of_sample"][0]["predicted"], []).append(run["run"])
    correlations = {run["run"]: run["driver_correlation_kinetic_pressure_shear_rate"] for run in runs}
    record = {
        "what": "segregation laws fitted on one DEM geometry and predicted on the others (issue 19, part 5)",
        "geometries": geometries,
        "campaign_runs": seeds,
        "predictions": [{k: v for k, v in p.items() if k != "per_size" and k != "per_intruder"} for p in predictions],
        "judgements": judgements,
        "default": {"law": default, "changed": default != DEFAULT_LAW},
        "driver_correlation_kinetic_pressure_shear_rate": correlations,
        "inputs": {
            "closure_fits.json": fits["provenance"],
            **{f"dem_campaign_predict_{r['run']}.json": r["provenance"] for r in runs},
            **{f"dem_mixture_{r['run']}.json": r["provenance"] for r in mixtures},
        },
        "unresolved_mixture_predictions": unresolved,
        "wall_time_s": time.perf_counter() - start,
        "provenance": provenance(__file__),
    }
    lines = [
        "# The segregation laws out of sample: the verdict over every DEM geometry",
        "",
        "Written by `python validation/dem/verdict.py` from `closure_fits.md` (the disk-belt cell, the GT2 cell and the chute, "
        "`out_of_sample.py`) and the campaign's predictions ("
        + ", ".join(f"`dem_campaign_predict_{r['run']}.md`" for r in runs)
        + "; `campaign_predict.py`)"
        + (
            f", and the mixture release{'s' if len(mixtures) > 1 else ''} "
            + ", ".join(f"`dem_mixture_{r['run']}.md`" for r in mixtures)
            + " (`campaign_mixture.py`)"
            if mixtures
            else ""
        )
        + ". Method, criterion and pooling: the script's docstring. Out-of-sample predictions in plain "
        "type, in-sample fits in *italics*; 95 % intervals. A fit on the no-segregation bound (c → ∞, B = 0), and a gravity law "
        "in the gravity-free shear, predict no segregation: their cells repeat its values, and they count as no segregation in the judgement. A sum with one term absent (a zero coefficient, or buoyancy in the gravity-free shear) counts as the law of its other term and is no competitor of its own. KL: mean over sizes of KL(DEM ‖ popbal); chute: RMS error of the six "
        "released intruders' rise velocities; mixture: L1 distance of the steady large-grain fraction profile from the DEM's. Seeds per campaign geometry: "
        + "; ".join(f"{g} {len(r)} ({', '.join(r)})" for g, r in seeds.items())
        + ". The stored cells have two seeds per size: every interval here is optimistic, and more so with one seed.",
        "",
        *table(predictions, geometries),
        "",
        "## Which law predicts each geometry best",
        "",
    ]
    for j in judgements:
        b = j["best"]
        lines.append(
            f"- **{j['geometry']}** ({j['metric']}): best out of sample {b['closure']} fitted on {b['fitted_on']}, "
            f"{b['value']:.3g} [{b['interval'][0]:.3g}, {b['interval'][1]:.3g}] against no segregation's "
            f"{j['no_segregation']['value']:.3g} [{j['no_segregation']['interval'][0]:.3g}, {j['no_segregation']['interval'][1]:.3g}]: "
            + (
                "clearly better than every other law and no segregation."
                if j["clearly_better"]
                else "worse than no segregation: no law predicts it."
                if b["interval"][0] > j["no_segregation"]["interval"][1]
                else "not clearly better (its interval overlaps another law's or no segregation's)."
            )
        )
    lines += ["", "## Where each law holds", "", *where_each_holds(judgements), "", "## The default", ""]
    if everywhere:
        lines.append(f"{default} is clearly better in every geometry, so it becomes the default.")
    else:
        lines.append(
            f"No law is clearly better in every geometry ({len([j for j in judgements if j['clearly_better']])} of {len(judgements)} "
            f"geometries have a clear winner), so by issue 19 part 6 the default stays the paper's law ({DEFAULT_LAW})."
        )
    lines += [
        "",
        "## What this does not support",
        "",
        separation_line(correlations),
        "- Magnitudes across diffusivity estimates: a histogram fit fixes the ratio of drift to diffusivity, and the cells' "
        "diffusivities are VACF upper bounds while the campaign's come from mean-squared displacements.",
        *(
            [
                "- The mixture at the coefficients popbal's mixture solver did not resolve (no prediction, so not in the "
                "judgement; their limit is complete segregation): " + "; ".join(unresolved) + "."
            ]
            if unresolved
            else []
        ),
        "- TAG's laws in the campaign's gravity geometries rest on a modelled pressure: the lid's load (none in the "
        "tilted chute) plus the lithostatic weight; the DEM's measured contact pressure is "
        + ", ".join(
            f"{r['contact_pressure_check']['ratio_min']:.2f}–{r['contact_pressure_check']['ratio_max']:.2f} ({r['run']})"
            for r in runs
            if r.get("contact_pressure_check")
        )
        + " times it (`campaign_predict.py`).",
    ]
    write_text_atomic(RESULTS / "closure_out_of_sample.json", json.dumps(record, indent=1) + "\n")
    text = with_provenance_line("\n".join(lines) + "\n", record["provenance"])
    write_text_atomic(RESULTS / "closure_out_of_sample.md", text)
    print(text)


if __name__ == "__main__":
    main()
