"""Pages generated at build time from the code and the stored results (called by ``conf.py``).

- :func:`api_pages` writes ``api/index.rst``: every name of ``popbal.__all__`` once, grouped by the
  subpackage that defines it, documented under the top-level ``popbal`` namespace only (so a
  re-exported object is never described twice).
- :func:`validation_pages` copies ``validation/results/*.md`` and their figures into
  ``validation/``, puts each report's figures first, and writes the index.
"""

from __future__ import annotations

import importlib
import re
import shutil
from pathlib import Path

import popbal

# subpackage of popbal → section title of the API reference, in reading order
SECTIONS = [
    ("fields", "Kinematic fields"),
    ("io", "Field files"),
    ("closures", "The model: closures and parameters"),
    ("solvers", "Intruders: steady states and transients"),
    ("operator", "The finite-volume operator"),
    ("lagrangian", "Markers and FTLE"),
    ("mixture", "Mixtures"),
    ("numerics", "Results and solve diagnostics"),
    ("piv", "PIV input"),
    ("dem", "The DEM engine"),
    ("fitting", "Fitting a law to data"),
    ("sweep", "Parameter sweeps"),
    ("errors", "Errors and warnings"),
]

# a few objects outside popbal.__all__ that the guide and the gallery use; documented once, here
EXTRA = [
    ("Sums of segregation terms", "popbal.closures", ["SegregationSum"]),  # skipped once popbal exports it
    ("Synthetic PIV files", "popbal.piv.synthetic", ["write_synthetic_piv", "SyntheticPIV"]),
    (
        "Exact solutions for verification",
        "popbal.verification",
        [
            "column_field",
            "rotating_cell_field",
            "rotating_cell_pressure",
            "power_law_exponent",
            "power_law_density",
            "exact_intruder_density",
            "observed_order",
        ],
    ),
]


def _section_of(name: str) -> str:
    obj = getattr(popbal, name)
    if isinstance(obj, type) and issubclass(obj, (Exception, Warning)):
        return "errors"
    module = getattr(obj, "__module__", "") or ""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "popbal" else "errors"


def _write_if_changed(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def api_pages(out: Path) -> None:
    names = [n for n in popbal.__all__ if n != "__version__"]
    grouped: dict[str, list[str]] = {}
    for name in names:
        grouped.setdefault(_section_of(name), []).append(name)
    known = [key for key, _ in SECTIONS]
    unknown = sorted(set(grouped) - set(known))
    lines = [
        "API reference",
        "=============",
        "",
        "Every public name of ``popbal`` (``popbal.__all__``), generated from the docstrings. Each",
        "object is documented once, under the name you import it by: ``popbal.steady_intruder``,",
        "not the module that defines it.",
        "",
        ".. currentmodule:: popbal",
        "",
        ".. data:: __version__",
        "",
        f"   The installed version (``{popbal.__version__}`` when this page was built); see :doc:`/changelog`.",
        "",
    ]
    for key, title in [*SECTIONS, *[(k, k) for k in unknown]]:
        members = grouped.get(key)
        if not members:
            continue
        lines += [title, "-" * len(title), "", ".. autosummary::", "   :toctree: generated", "", *[f"   {m}" for m in sorted(members)], ""]
    lines += ["Beyond ``popbal.__all__``", "-------------------------", ""]
    exported = {id(getattr(popbal, n)) for n in names}
    extras: set[str] = set()
    for title, module, members in EXTRA:
        members = [m for m in members if id(getattr(importlib.import_module(module), m)) not in exported]
        if not members:
            continue
        extras |= {f"{module}.{m}" for m in members}
        lines += [
            title,
            "~" * len(title),
            "",
            f".. currentmodule:: {module}",
            "",
            ".. autosummary::",
            "   :toctree: generated",
            "",
            *[f"   {m}" for m in members],
            "",
        ]
    _write_if_changed(out / "index.rst", "\n".join(lines))
    # stubs of names that left the list (a rename, a name now exported at the top level)
    documented = {f"popbal.{n}" for n in names} | extras
    for stub in (out / "generated").glob("*.rst"):
        if stub.stem not in documented:
            stub.unlink()


# ------------------------------------------------------------------------------------ validation

# report → (page group, figures shown before the report's text)
VALIDATION = {
    "Markers and the Eulerian solution": [
        ("markers_paper_tau", []),
        ("convergence", []),
        ("reference_small_noise", []),
        ("fig3_converged", ["fig3_converged.png"]),
    ],
    "Accuracy at high Péclet number": [
        ("bench_accuracy", ["bench_accuracy.png"]),
        ("bench_accuracy_specification", ["bench_accuracy_specification.png"]),
        ("transient_accuracy", []),
    ],
    "Cost and scaling": [
        ("benchmarks", []),
        ("scaling_superlu", []),
        ("scaling_iterative", []),
        ("scaling_pardiso", []),
        ("bench_lagrangian", []),
    ],
    "Mixtures": [
        ("mixture_accuracy", ["mixture_lognormal_d10_d50_d90.png"]),
        ("mixture_convergence", ["mixture_bidisperse_classes.png"]),
        ("mixture_quantiles", ["mixture_quantiles_d50.png"]),
        ("bench_mixture", ["mixture_lognormal_mean_size.png"]),
        ("bench_lu_block", []),
        ("bench_solver_threads", []),
        ("mixture_default", []),
        ("mixture_adaptive", []),
        ("mixture_screening", []),
    ],
    "The segregation laws out of sample": [
        ("closure_out_of_sample", []),
        ("closure_fits", []),
        ("dem_driver_collinearity", []),
        ("dem_campaign_predict_a_seed1", ["dem_campaign_predict_a_seed1.png"]),
        ("dem_campaign_predict_a_seed2", ["dem_campaign_predict_a_seed2.png"]),
        ("dem_campaign_predict_b_seed1", ["dem_campaign_predict_b_seed1.png"]),
        ("dem_campaign_predict_b_seed2", ["dem_campaign_predict_b_seed2.png"]),
        ("dem_campaign_predict_c_seed1", ["dem_campaign_predict_c_seed1.png"]),
        ("dem_campaign_predict_d_seed1", ["dem_campaign_predict_d_seed1.png"]),
        ("dem_campaign_predict_a_seed3", ["dem_campaign_predict_a_seed3.png"]),
        ("dem_campaign_predict_c_seed2", ["dem_campaign_predict_c_seed2.png"]),
        ("dem_campaign_predict_f_seed1", ["dem_campaign_predict_f_seed1.png"]),
        ("dem_campaign_predict_d_seed2", ["dem_campaign_predict_d_seed2.png"]),
        ("dem_campaign_predict_d_seed3", ["dem_campaign_predict_d_seed3.png"]),
        ("dem_campaign_predict_f_seed2", ["dem_campaign_predict_f_seed2.png"]),
        ("dem_campaign_predict_c_seed3", ["dem_campaign_predict_c_seed3.png"]),
        ("dem_campaign_predict_b_seed3", ["dem_campaign_predict_b_seed3.png"]),
        ("dem_campaign_predict_f_seed3", ["dem_campaign_predict_f_seed3.png"]),
        ("dem_campaign_predict_d_seed4", ["dem_campaign_predict_d_seed4.png"]),
        ("dem_campaign_predict_g_seed1", ["dem_campaign_predict_g_seed1.png"]),
        ("dem_campaign_predict_g_seed2", ["dem_campaign_predict_g_seed2.png"]),
        ("dem_campaign_predict_g_seed3", ["dem_campaign_predict_g_seed3.png"]),
        ("dem_campaign_predict_h_seed1", ["dem_campaign_predict_h_seed1.png"]),
        ("dem_campaign_predict_h_seed2", ["dem_campaign_predict_h_seed2.png"]),
        ("dem_campaign_predict_h_seed3", ["dem_campaign_predict_h_seed3.png"]),
        ("dem_campaign_a_seed1", []),
        ("dem_campaign_a_seed2", []),
        ("dem_campaign_b_seed1", []),
        ("dem_campaign_b_seed2", []),
        ("dem_campaign_c_seed1", []),
        ("dem_campaign_d_seed1", []),
        ("dem_campaign_a_seed3", []),
        ("dem_campaign_c_seed2", []),
        ("dem_campaign_f_seed1", []),
        ("dem_campaign_d_seed2", []),
        ("dem_campaign_d_seed3", []),
        ("dem_campaign_f_seed2", []),
        ("dem_campaign_c_seed3", []),
        ("dem_campaign_b_seed3", []),
        ("dem_campaign_f_seed3", []),
        ("dem_campaign_d_seed4", []),
        ("dem_campaign_g_seed1", []),
        ("dem_campaign_g_seed2", []),
        ("dem_campaign_g_seed3", []),
        ("dem_campaign_h_seed1", []),
        ("dem_campaign_h_seed2", []),
        ("dem_campaign_h_seed3", []),
        ("dem_mixture_e_seed1", ["dem_mixture_e_seed1.png"]),
        ("dem_mixture_e_seed3", ["dem_mixture_e_seed3.png"]),
        ("dem_mixture_e_seed4", ["dem_mixture_e_seed4.png"]),
        ("dem_mixture_e_seed5", ["dem_mixture_e_seed5.png"]),
        ("dem_campaign_diffusivity", []),
        ("dem_campaign_budget", []),
        ("dem_belt_order", []),
    ],
    "Against a DEM": [
        ("dem_comparison", ["dem_fig3.png", "dem_misfit.png"]),
        ("dem_segregation", ["dem_segregation_residuals.png"]),
        ("dem_c_two_ways", []),
        ("chute", ["chute_profiles.png"]),
        ("dem_gt2", []),
        ("dem_gt2_segregation", []),
        ("dem_gt2_c_two_ways", []),
        ("dem_gt2_joint_fit", []),
        ("dem_gt2_interaction", []),
        ("default_field_profile", []),
        ("literature_constants", []),
    ],
}

# reports that share a title are told apart in the navigation
TITLE_SUFFIX = {"scaling_superlu": "SuperLU", "scaling_iterative": "iterative solver", "scaling_pardiso": "PARDISO"}

# the reports were written for the developers; in the docs the older reference model is named by
# what it is, and a figure the page already shows first is not linked a second time
_WORDING = [
    (re.compile(r"MODEL\.md §7's (field|model|profile)"), r"the specification \1"),
    (re.compile(r"MODEL\.md §7"), "specification"),
    (re.compile(r"MODEL\.md(?: §\d+)?"), "the model's specification"),
    (re.compile(r"\s*\([^()]*\bissue \d+[^()]*\)"), ""),  # "(issue 21, part 5)", "(before issue 12)"
    (re.compile(r"issue \d+'s targets"), "the targets"),
    (re.compile(r"[Tt]argets of issue \d+"), "Targets"),
    (re.compile(r",?\s*(?:since|before|after) issue \d+"), ""),
]


def _clean(text: str) -> str:
    for pattern, repl in _WORDING:
        text = pattern.sub(repl, text)
    return text


def validation_pages(results: Path, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    figures = out / "figures"
    figures.mkdir(exist_ok=True)
    for png in sorted(results.glob("*.png")):
        target = figures / png.name
        if not target.exists() or target.stat().st_mtime < png.stat().st_mtime:
            shutil.copy2(png, target)
    index = [
        "Validation and benchmarks",
        "=========================",
        "",
        "The reports below are written by the scripts of ``validation/`` into ``validation/results/``",
        "and copied here unchanged in their numbers when the documentation is built. Times were measured",
        "on a shared 2-core machine and are upper bounds for a quiet one; the other numbers do not depend",
        "on the machine. Where a report names the **specification** model, it means the earlier reference",
        "model: the analytic field with its kinetic pressure highest at the belt",
        "(``popbal.fields.perpetual_avalanche.SPECIFICATION_PRESSURE``) and large grains towards lower K,",
        "on which the verification studies were measured; *default* is today's default model.",
        "",
    ]
    listed = {stem for reports in VALIDATION.values() for stem, _ in reports}
    others = [(p.stem, []) for p in sorted(results.glob("*.md")) if p.stem not in listed]
    groups = {**VALIDATION, "Other reports": others} if others else VALIDATION
    for group, reports in groups.items():
        index += [group, "-" * len(group), "", ".. toctree::", "   :maxdepth: 1", ""]
        for stem, shown in reports:
            source = results / f"{stem}.md"
            if not source.exists():
                continue
            text = _clean(source.read_text(encoding="utf-8"))
            lines = text.splitlines()
            title = lines[0] if lines and lines[0].startswith("# ") else f"# {stem}"
            if stem in TITLE_SUFFIX:
                title = f"{title}: {TITLE_SUFFIX[stem]}"
            body = lines[1:] if lines and lines[0].startswith("# ") else lines
            # images inside the report point to files beside it: now under figures/
            body = [re.sub(r"!\[([^\]]*)\]\(([^)/]+\.png)\)", r"![\1](figures/\2)", line) for line in body]
            head = [title, ""]
            if not shown:  # the report's own first figure moves to the top: the picture first, the numbers second
                first = next((i for i, line in enumerate(body) if line.lstrip().startswith("![")), None)
                if first is not None:
                    head += [body.pop(first).strip(), ""]
            already = {m for line in head + body for m in re.findall(r"figures/([^)]+\.png)", line)}
            for png in shown:
                if (results / png).exists() and png not in already:
                    head += [f"![{png}](figures/{png})", ""]
            head += [f"*Written by the validation scripts into* ``validation/results/{stem}.md``.", ""]
            _write_if_changed(out / f"{stem}.md", "\n".join(head + body) + "\n")
            index.append(f"   {stem}")
        index.append("")
    _write_if_changed(out / "index.rst", "\n".join(index))
