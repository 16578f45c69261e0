"""The order of the validation studies, and a runner that rebuilds any result file from its inputs (issue 20, part 5).

    python validation/run_all.py --list                                 # the plan: studies in order, outputs, inputs, run times
    python validation/run_all.py validation/results/fig3_converged.md   # rebuild one file (and what it is built from)
    python validation/run_all.py dem_c_two_ways.md --dry-run            # print the commands only
    python validation/run_all.py dem_gt2_joint_fit.json --only          # only the script that writes it, on the stored inputs

Every study below is one command; it names the files it writes (``validation/results/``
and ``grids/``) and the files it reads (results of other studies, data sets under
``grids/``, DEM runs under ``validation/dem/runs/``). A study depends on the studies that
write its inputs; the order is a topological sort of that graph (read from each script's
docstring, ``validation/dem/README.md`` and the README's "Validation and benchmarks").

Rebuilding a file runs its writer after every analysis study upstream of it, in order
(``--only``: the writer alone, on the stored inputs). LAMMPS runs (``run_cell.py``,
``chute.py run``: hours) are inputs, not rebuilt: one that is missing is reported with
its command and the rebuild stops (``--dem-runs``: run the missing ones first). Result
files that no study writes are reported by ``--list`` as orphans. The run times quoted
are the measured ones of the READMEs (else of the script's docstring), on this 2-core
machine, usually shared.
"""

from __future__ import annotations

import argparse
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from graphlib import TopologicalSorter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = "validation/results"
RUNS = "validation/dem/runs"
DEM_FIELD = "grids/dem_perpetual_avalanche_124x33.vtu"
DEM_HISTOGRAMS = "grids/dem_intruder_histograms_124x33.npz"


@dataclass(frozen=True)
class Study:
    """One command of the plan: what it writes, what it reads, how long it took.

    Parameters
    ----------
    name
        Short identifier (unique).
    command
        The arguments after ``python``, relative to the repository root; the first is the script.
    outputs
        Files written, relative to the repository root.
    inputs
        Files read that other studies (or DEM runs) write, relative to the repository root.
    runtime
        Measured run time as quoted, with where it is quoted (``"–"`` if nowhere).
    writers
        The scripts whose text writes the outputs (default: the command's script).
    dem_run
        A LAMMPS run (an input of the analyses; rebuilt only on request).
    """

    name: str
    command: tuple[str, ...]
    outputs: tuple[str, ...]
    inputs: tuple[str, ...] = ()
    runtime: str = "–"
    writers: tuple[str, ...] = ()
    dem_run: bool = False

    @property
    def script(self) -> str:
        """The script the command runs."""
        return self.command[0]

    @property
    def sources(self) -> tuple[str, ...]:
        """The scripts whose text writes the outputs."""
        return self.writers or (self.script,)

    def shell(self) -> str:
        """The command as one would type it."""
        return shlex.join(["python", *self.command])


def _results(*names: str) -> tuple[str, ...]:
    return tuple(f"{RESULTS}/{name}" for name in names)


def _runs(*names: str) -> tuple[str, ...]:
    return tuple(f"{RUNS}/{name}.npz" for name in names)


def _cell_run(name: str, arguments: str, runtime: str) -> Study:
    return Study(
        f"run {name}",
        ("validation/dem/run_cell.py", name, *shlex.split(arguments)),
        (f"{RUNS}/{name}.npz", f"{RUNS}/{name}.json"),
        runtime=runtime,
        dem_run=True,
    )


def _chute_run(name: str, arguments: str, runtime: str) -> Study:
    return Study(
        f"run chute_{name}",
        ("validation/dem/chute.py", "run", name, *shlex.split(arguments)),
        (f"{RUNS}/chute_{name}.npz", f"{RUNS}/chute_{name}.json"),
        runtime=runtime,
        dem_run=True,
    )


DEM_README = "validation/dem/README.md"
#: The finished runs of the shear campaign (geometry letter and seed), with their measured wall times.
CAMPAIGN_RUNS = {
    "a_seed1": "99 min wall on a loaded machine",
    "b_seed1": "92 min wall",
    "a_seed2": "114 min wall over two calls on a loaded machine",
    "c_seed1": "166 min wall over two calls on a loaded machine",
    "b_seed2": "112 min wall over two calls on a loaded machine",
    "d_seed1": "67 min wall beside another run",
    "a_seed3": "95 min wall over two calls beside another run",
    "c_seed2": "140 min wall over two calls beside other runs",
    "f_seed1": "64 min wall beside another run",
    "d_seed2": "60 min wall beside another run",
    "d_seed3": "98 min wall over two calls beside other runs",
    "f_seed2": "89 min wall in one call beside other runs",
    "c_seed3": "208 min wall over three calls beside other runs",
    "b_seed3": "111 min wall over three calls beside other runs",
    "f_seed3": "70 min wall over two calls beside other runs",
    "d_seed4": "74 min wall in one call",
    "g_seed1": "110 min wall over two calls (130 s, paused for timings, then 250 s)",
    "g_seed2": "89 min wall in one call beside other work",
    "g_seed3": "147 min wall over two calls, about 69 of them paused while g_seed2 ran",
    "h_seed1": "121 min wall over two calls (103 min to 200 s, about 25 of them beside h_seed2 and the test suite, then 18 min)",
    "h_seed2": "84 min wall over three calls (13 min to 20 s beside h_seed1, 21 min to 90 s, then 50 min)",
    "h_seed3": "81 min wall in one call beside other work",
}
#: Flow seconds of the campaign runs that stopped short of the usual 310 (they continue from their last checkpoint).
CAMPAIGN_DURATIONS = {"g_seed1": "250", "g_seed2": "250", "g_seed3": "250", "h_seed1": "250", "h_seed2": "250", "h_seed3": "250"}
#: The finished mixture runs of the campaign (geometry e): flow seconds, measured wall times and any further campaign.py options.
MIXTURE_RUNS = {
    "e_seed1": ("240", "48 min wall on a loaded machine"),
    "e_seed3": ("240", "39 min wall beside another run"),
    "e_seed4": ("240", "56 min wall beside other runs", "--lid-landing-speed", "0.5"),
    "e_seed5": ("240", "31 min wall in one call beside another run", "--lid-landing-speed", "0.5"),
}


def _campaign_analyses(run: str) -> tuple[Study, Study]:
    """The reduction of one campaign run and its out-of-sample prediction."""
    state = f"{RUNS}/campaign/{run}/state.json"
    return (
        Study(f"dem_campaign_{run}", ("validation/dem/campaign_reduce.py", run), _results(f"dem_campaign_{run}.md"), (state,), "seconds"),
        Study(
            f"dem_campaign_predict_{run}",
            ("validation/dem/campaign_predict.py", run),
            _results(*(f"dem_campaign_predict_{run}.{ext}" for ext in ("json", "md", "png"))),
            (*_results("closure_fits.json"), state),
            "about 20 s",
        ),
    )


GT2 = "--belt gt2 --belt-friction 3 --belt-rolling-friction 4.56 --tilt 24.5 --spin-up 20"
DISK_INTRUDER_RUNS = ("s1.2", "s1.2b", "s1.6", "s1.6b", "s2.1", "s2.1b", "s3.4", "s3.4b", "s4.9", "s4.9b")
GT2_INTRUDER_RUNS = ("gt2_s4.9", "gt2_s4.9b", "gt2_mixa", "gt2_mixb")

#: The LAMMPS runs (commands and measured wall times of validation/dem/README.md; gt2_roll, gt2_tune*: gt2.py's docstring).
DEM_RUNS: tuple[Study, ...] = (
    _cell_run("field", "--duration 150 --spin-up 20 --seed 1", f"17 min ({DEM_README})"),
    _cell_run("s1.2", "--intruders 1.2:3 --duration 100 --spin-up 20 --seed 2", f"12 min ({DEM_README})"),
    _cell_run("s1.2b", "--intruders 1.2:3 --duration 200 --spin-up 20 --seed 12", f"22 min ({DEM_README})"),
    _cell_run("s1.6", "--intruders 1.6:3 --duration 100 --spin-up 20 --seed 6", f"846 s ({DEM_README})"),
    _cell_run("s1.6b", "--intruders 1.6:3 --duration 200 --spin-up 20 --seed 16", f"1 719 s ({DEM_README})"),
    _cell_run("s2.1", "--intruders 2.1:3 --duration 100 --spin-up 20 --seed 3", f"12 min ({DEM_README})"),
    _cell_run("s2.1b", "--intruders 2.1:3 --duration 200 --spin-up 20 --seed 13", f"22 min ({DEM_README})"),
    _cell_run("s3.4", "--intruders 3.4:1 --duration 300 --spin-up 20 --seed 4", f"33 min ({DEM_README})"),
    _cell_run("s3.4b", "--intruders 3.4:1 --duration 300 --spin-up 20 --seed 14", f"33 min ({DEM_README})"),
    _cell_run("s4.9", "--intruders 4.9:1 --duration 300 --spin-up 20 --seed 5", f"33 min ({DEM_README})"),
    _cell_run("s4.9b", "--intruders 4.9:1 --duration 300 --spin-up 20 --seed 15", f"33 min ({DEM_README})"),
    _cell_run("gt2_field", "--belt gt2 --duration 30 --spin-up 20 --seed 1", f"639 s ({DEM_README})"),
    _cell_run("gt2_roll", "--belt gt2 --belt-rolling-friction 4.56 --duration 15 --spin-up 15 --seed 21", "394 s (gt2.py docstring)"),
    _cell_run(
        "gt2_tune2",
        "--belt gt2 --belt-friction 3 --belt-rolling-friction 4.56 --duration 15 --spin-up 15 --seed 22",
        "402 s (gt2.py docstring)",
    ),
    _cell_run(
        "gt2_tune3",
        "--belt gt2 --belt-friction 3 --belt-rolling-friction 4.56 --tilt 24.5 --duration 15 --spin-up 15 --seed 23",
        "366 s (gt2.py docstring)",
    ),
    _cell_run("gt2_s4.9", f"{GT2} --intruders 4.9:3 --duration 150 --seed 24", f"1 528 s ({DEM_README})"),
    _cell_run("gt2_s4.9b", f"{GT2} --intruders 4.9:3 --duration 100 --seed 25", f"830 s ({DEM_README})"),
    _cell_run("gt2_mixa", f"{GT2} --intruders 1.6:3,2.1:3,3.4:3 --duration 150 --seed 31", f"2 582 s, loaded machine ({DEM_README})"),
    _cell_run("gt2_mixb", f"{GT2} --intruders 1.6:3,2.1:3,3.4:3 --duration 150 --seed 32", f"2 345 s ({DEM_README})"),
    _chute_run("a", "--tilt 19 --intruders 1.6:1,2.1:1,3.4:1,4.9:1 --spin-up 40 --duration 30 --seed 1", f"696 s ({DEM_README})"),
    _chute_run("b", "--tilt 19.5 --intruders 1.6:1,2.1:1,3.4:1,4.9:1 --spin-up 30 --duration 25 --seed 2", f"655 s ({DEM_README})"),
    _chute_run("c", "--tilt 21 --intruders 1.6:1,2.1:1,3.4:1,4.9:1 --spin-up 10 --duration 30 --seed 3", f"524 s ({DEM_README})"),
    _chute_run("d", "--tilt 21 --intruders 3.4:1,4.9:1 --spin-up 8 --duration 25 --seed 4", f"305 s ({DEM_README})"),
    *(
        Study(
            f"run campaign {run}",
            ("validation/dem/campaign.py", run[0], "--seed", run.split("seed")[1], "--duration", CAMPAIGN_DURATIONS.get(run, "310")),
            (f"{RUNS}/campaign/{run}/state.json",),
            runtime=f"{wall}, restartable ({RUNS}/campaign/{run}.log)",
            dem_run=True,
        )
        for run, wall in CAMPAIGN_RUNS.items()
    ),
    *(
        Study(
            f"run campaign {run}",
            ("validation/dem/campaign.py", run[0], "--seed", run.split("seed")[1], "--duration", duration, *options),
            (f"{RUNS}/campaign/{run}/state.json",),
            runtime=f"{wall}, restartable ({RUNS}/campaign/{run}.log)",
            dem_run=True,
        )
        for run, (duration, wall, *options) in MIXTURE_RUNS.items()
    ),
)

#: The studies that write result files, in the order they are listed (the run order is the topological sort).
STUDIES: tuple[Study, ...] = (
    # verification and convergence on the analytic field
    Study(
        "convergence",
        ("validation/convergence.py",),
        _results(
            "convergence.md",
            "convergence_eulerian.png",
            "convergence_markers_N.png",
            "convergence_markers_dt.png",
            "convergence_exact_dt.png",
        ),
        runtime="~12 min (README); ~15 min (docstring)",
    ),
    Study(
        "reference_small_noise",
        ("validation/reference_small_noise.py",),
        _results("reference_small_noise.md"),
        runtime="~10 min (docstring)",
    ),
    Study("markers_paper_tau", ("validation/markers_paper_tau.py",), _results("markers_paper_tau.md"), runtime="~10 min (docstring)"),
    Study("transient_accuracy", ("validation/transient_accuracy.py",), _results("transient_accuracy.md"), runtime="~4 min (docstring)"),
    Study("fig3", ("validation/fig3.py",), _results("fig3_converged.md", "fig3_converged.png"), runtime="~1 min (docstring)"),
    Study(
        "fig4_ftle",
        ("validation/fig4_ftle.py",),
        _results("fig4_ftle_forward.png", "fig4_ftle_backward.png"),
        runtime="< 1 min (docstring)",
    ),
    Study("fig5_stress_fractions", ("validation/fig5_stress_fractions.py",), _results("fig5_stress_fractions.png")),
    Study("adaptive_limits", ("validation/adaptive_limits.py",), _results("adaptive_limits.md"), runtime="about three minutes (docstring)"),
    # mixtures
    Study(
        "mixture_maps",
        ("validation/mixture_maps.py",),
        _results(
            *(f"mixture_{kind}_{what}.png" for kind in ("bidisperse", "lognormal") for what in ("mean_size", "d10_d50_d90", "classes"))
        ),
        runtime="about half a minute (docstring)",
    ),
    Study(
        "bench_mixture",
        ("validation/bench_mixture.py",),
        _results("mixture_convergence.md", "bench_mixture.md"),
        runtime="about 10 min (docstring)",
    ),
    Study("bench_lu_block", ("validation/bench_lu_block.py",), _results("bench_lu_block.md"), runtime="about a minute (docstring)"),
    Study(
        "bench_solver_threads",
        ("validation/bench_solver_threads.py",),
        _results("bench_solver_threads.md"),
        runtime="about 7 minutes (docstring)",
    ),
    Study("mixture_accuracy", ("validation/mixture_accuracy.py",), _results("mixture_accuracy.md"), runtime="about 6 min (docstring)"),
    Study("mixture_adaptive", ("validation/mixture_adaptive.py",), _results("mixture_adaptive.md"), runtime="about 15 min (docstring)"),
    Study(
        "mixture_screening",
        ("validation/mixture_screening.py",),
        _results("mixture_screening.md"),
        runtime="about eight minutes (docstring)",
    ),
    Study("mixture_default", ("validation/mixture_default.py",), _results("mixture_default.md"), runtime="about 2 min (docstring)"),
    Study("mixture_solvers", ("validation/mixture_solvers.py",), _results("mixture_solvers.md"), runtime="about 10 min (docstring)"),
    Study(
        "mixture_quantiles",
        ("validation/mixture_quantiles.py",),
        _results("mixture_quantiles.md", "mixture_quantiles_d50.png"),
        runtime="about 4 min (docstring)",
    ),
    # benchmarks
    Study("bench_lagrangian", ("validation/bench_lagrangian.py",), _results("bench_lagrangian.md"), runtime="about 3 min (docstring)"),
    Study(
        "bench_anchors",
        ("validation/bench_anchors.py",),
        _results("benchmarks.md"),
        runtime="about 6 min (README); about 10 min (docstring)",
    ),
    Study(
        "bench_accuracy",
        ("validation/bench_accuracy.py",),
        _results("bench_accuracy.md", "bench_accuracy.png"),
        runtime="~6 min (docstring)",
    ),
    Study(
        "bench_accuracy_specification",
        ("validation/bench_accuracy.py", "--model", "specification"),
        _results("bench_accuracy_specification.md", "bench_accuracy_specification.png"),
        runtime="~6 min (docstring, the default model)",
    ),
    *(
        Study(
            f"bench_scaling_{solver}",
            ("validation/bench_scaling.py", "--solver", solver),
            _results(f"scaling_{solver}.md", f"scaling_{solver}.png"),
            runtime="about 10 min per solver (docstring)",
        )
        for solver in ("superlu", "pardiso", "iterative")
    ),
    # the DEM cell with the disk belt
    Study(
        "dem_calibration",
        ("validation/dem/calibrate.py",),
        _results("dem_calibration.md"),
        runtime="4 LAMMPS cases, ≈ 2 min of one core each (docstring)",
    ),
    Study(
        "build_grids",
        ("validation/dem/build_grids.py",),
        (DEM_FIELD, DEM_FIELD.replace(".vtu", ".json"), DEM_HISTOGRAMS, DEM_HISTOGRAMS.replace(".npz", ".json")),
        (*_runs("field", *DISK_INTRUDER_RUNS), *_results("dem_segregation.json")),  # the measured τ of the field's metadata
        runtime=f"seconds ({DEM_README})",
    ),
    Study(
        "default_field_profile",
        ("validation/default_field_profile.py",),
        _results("default_field_profile.md"),
        (DEM_FIELD,),
    ),
    Study(
        "dem_comparison",
        ("validation/dem/compare.py",),
        _results(
            "dem_comparison.md",
            "dem_comparison.json",
            "dem_fig3.png",
            "dem_misfit.png",
            *(f"dem_field/figure2_{name}.png" for name in ("kinetic_pressure", "shear_rate", "u_x", "u_z")),
        ),
        (DEM_FIELD, DEM_HISTOGRAMS, *_runs("field", *DISK_INTRUDER_RUNS)),
        runtime=f"2–5 min, measured 141–289 s ({DEM_README})",
        writers=("validation/dem/compare.py", "validation/dem/report.py"),
    ),
    Study(
        "dem_segregation",
        ("validation/dem/segregation.py",),
        _results("dem_segregation.md", "dem_segregation.json", "dem_segregation_residuals.png"),
        _runs("field", *DISK_INTRUDER_RUNS),
        runtime=f"17–60 s ({DEM_README})",
    ),
    Study(
        "dem_c_two_ways",
        ("validation/dem/c_two_ways.py",),
        _results("dem_c_two_ways.md", "dem_c_two_ways.json"),
        (DEM_FIELD, DEM_HISTOGRAMS, *_results("dem_segregation.json", "dem_comparison.json"), *_runs(*DISK_INTRUDER_RUNS)),
        runtime=f"about 5 min, measured 288 s ({DEM_README})",
    ),
    # the periodic chute
    Study(
        "chute_scan",
        ("validation/dem/chute.py", "scan", "--tilts", "19,19.75,20.5", "--duration", "15", "--width", "20", "--polydispersity", "0.05"),
        _results("chute_scan.md", "chute_scan.json"),
        runtime=f"194 s of LAMMPS ({DEM_README})",
    ),
    Study(
        "chute",
        ("validation/dem/chute.py", "analyse"),
        (*_results("chute.md", "chute.json", "chute_profiles.png"), "grids/dem_chute_profiles.npz", "grids/dem_chute_profiles.json"),
        (*_results("dem_segregation.json"), *_runs("chute_a", "chute_b", "chute_c", "chute_d")),
        writers=("validation/dem/chute_analysis.py",),
    ),
    # the GT2-like belt
    Study(
        "dem_gt2",
        ("validation/dem/gt2.py",),
        _results("dem_gt2.md", "dem_gt2.json"),
        _runs("field", "gt2_field", "gt2_roll", "gt2_tune2", "gt2_tune3", "gt2_s4.9", "gt2_s4.9b"),
    ),
    Study(
        "dem_gt2_segregation",
        ("validation/dem/gt2_segregation.py",),
        _results("dem_gt2_segregation.md", "dem_gt2_segregation.json"),
        _runs(*GT2_INTRUDER_RUNS, "gt2_tune3", "field", "s4.9", "s4.9b"),
        runtime=f"29 s ({DEM_README})",
    ),
    Study(
        "dem_gt2_interaction",
        ("validation/dem/gt2_interaction.py",),
        _results("dem_gt2_interaction.md", "dem_gt2_interaction.json"),
        (*_results("dem_gt2_segregation.json"), *_runs(*GT2_INTRUDER_RUNS)),
        runtime=f"51–54 s ({DEM_README})",
    ),
    Study(
        "dem_gt2_c_two_ways",
        ("validation/dem/gt2_c_two_ways.py",),
        _results("dem_gt2_c_two_ways.md", "dem_gt2_c_two_ways.json"),
        (*_results("dem_gt2_segregation.json"), *_runs(*GT2_INTRUDER_RUNS)),
        runtime=f"326 s ({DEM_README})",
    ),
    Study(
        "dem_gt2_joint_fit",
        ("validation/dem/gt2_joint_fit.py",),
        _results("dem_gt2_joint_fit.md", "dem_gt2_joint_fit.json"),
        (*_results("dem_gt2_segregation.json", "dem_gt2_c_two_ways.json"), *_runs(*GT2_INTRUDER_RUNS)),
        runtime="602 s (docstring)",
    ),
    # issue 19: the laws out of sample, the shear campaign's budget
    Study(
        "closure_fits",
        ("validation/dem/out_of_sample.py",),
        _results("closure_fits.md", "closure_fits.json"),
        (
            DEM_FIELD,
            DEM_HISTOGRAMS,
            "grids/dem_chute_profiles.npz",
            *_results("dem_segregation.json", "dem_gt2_segregation.json"),
            *_runs("field", *DISK_INTRUDER_RUNS, *GT2_INTRUDER_RUNS, "chute_c", "chute_d"),
        ),
        runtime="≈ 3–5 min on one core (docstring)",
    ),
    Study(
        "dem_campaign_budget",
        ("validation/dem/campaign_budget.py",),
        _results("dem_campaign_budget.md"),
        runtime="a 3 s LAMMPS pilot per campaign geometry",
    ),
    *(study for run in CAMPAIGN_RUNS for study in _campaign_analyses(run)),
    Study(
        "dem_driver_collinearity",
        ("validation/dem/driver_collinearity.py", *CAMPAIGN_RUNS),
        _results("dem_driver_collinearity.md", "dem_driver_collinearity.json"),
        ("grids/dem_chute_profiles.npz", *(f"{RUNS}/campaign/{run}/state.json" for run in CAMPAIGN_RUNS)),
        "seconds",
    ),
    *(
        Study(
            f"dem_mixture_{run}",
            ("validation/dem/campaign_mixture.py", run),
            _results(*(f"dem_mixture_{run}.{ext}" for ext in ("md", "json", "png"))),
            (*_results("closure_fits.json"), f"{RUNS}/campaign/{run}/state.json"),
            "about 3 min",
        )
        for run in MIXTURE_RUNS
    ),
    Study(
        "dem_campaign_diffusivity",
        ("validation/dem/campaign_diffusivity.py", *CAMPAIGN_RUNS),
        _results("dem_campaign_diffusivity.md", "dem_campaign_diffusivity.json"),
        (*_results("dem_segregation.json"), *(f"{RUNS}/campaign/{run}/state.json" for run in CAMPAIGN_RUNS)),
        "about 20 s",
    ),
    Study(
        "closure_out_of_sample",
        ("validation/dem/verdict.py",),
        _results("closure_out_of_sample.md", "closure_out_of_sample.json"),
        inputs=_results(
            "closure_fits.json",
            *(f"dem_campaign_predict_{run}.json" for run in CAMPAIGN_RUNS),
            *(f"dem_mixture_{run}.json" for run in MIXTURE_RUNS),
        ),
        runtime="seconds",
    ),
    Study(
        "dem_belt_order",
        ("validation/dem/belt_order.py",),
        _results("dem_belt_order.md"),
        runtime="LAMMPS, about 10–20 min on one core (docstring)",
    ),
)

#: Result files no study writes, and why.
KNOWN_ORPHANS = {
    f"{RESULTS}/literature_constants.md": "written by hand: the constants of the segregation laws checked against the literature (cited by popbal/closures/segregation.py)"
}

ALL: tuple[Study, ...] = DEM_RUNS + STUDIES


def writers() -> dict[str, Study]:
    """Every file a study writes → that study."""
    table: dict[str, Study] = {}
    for study in ALL:
        for output in study.outputs:
            if output in table:
                raise ValueError(f"{output} is written by both {table[output].name} and {study.name}")
            table[output] = study
    return table


def dependencies() -> dict[str, set[str]]:
    """Study name → the names of the studies that write its inputs."""
    table = writers()
    return {study.name: {table[path].name for path in study.inputs if path in table} for study in ALL}


def study_order() -> list[Study]:
    """All studies, every one after those it depends on (ties in the order of :data:`DEM_RUNS` and :data:`STUDIES`)."""
    by_name = {study.name: study for study in ALL}
    sorter = TopologicalSorter(dependencies())
    sorter.prepare()
    order: list[Study] = []
    rank = {study.name: k for k, study in enumerate(ALL)}
    while sorter.is_active():
        ready = sorted(sorter.get_ready(), key=rank.__getitem__)
        order += [by_name[name] for name in ready]
        sorter.done(*ready)
    return order


def result_files() -> list[str]:
    """The files under ``validation/results/``, relative to the repository root."""
    return sorted(path.relative_to(ROOT).as_posix() for path in (ROOT / RESULTS).rglob("*") if path.is_file())


def orphans() -> list[str]:
    """The files of ``validation/results/`` that no study writes."""
    table = writers()
    return [path for path in result_files() if path not in table]


def resolve(name: str) -> str:
    """The output path (relative to the repository root) that ``name`` means.

    Accepts ``validation/results/X``, ``results/X``, ``X`` (a file of ``validation/results/``) or
    a path under ``grids/``; absolute paths inside the repository too.

    Raises
    ------
    SystemExit
        If no study writes it (the message lists the known result files).
    """
    table = writers()
    path = Path(name)
    if path.is_absolute():
        try:
            name = path.resolve().relative_to(ROOT).as_posix()
        except ValueError:
            pass
    name = name.removeprefix("./")
    for candidate in (name, f"validation/{name}", f"{RESULTS}/{name}"):
        if candidate in table:
            return candidate
    known = sorted(path for path in table if path.startswith(f"{RESULTS}/"))
    orphan = next((path for path in orphans() if path in (name, f"{RESULTS}/{name}", f"validation/{name}")), None)
    hint = f" ({orphan} is an orphan: {KNOWN_ORPHANS.get(orphan, 'no script writes it')})" if orphan else ""
    raise SystemExit(f"run_all.py: no study writes {name!r}{hint}. Known result files:\n  " + "\n  ".join(known))


def plan(target: str, *, only: bool = False, dem_runs: bool = False) -> tuple[list[Study], list[Study]]:
    """The studies to run to rebuild ``target``, in order, and the DEM runs it needs that are missing.

    Parameters
    ----------
    target
        An output path as returned by :func:`resolve`.
    only
        Only the study that writes ``target`` (on the stored inputs).
    dem_runs
        Run the missing DEM runs too (else they are returned as missing and not run).

    Returns
    -------
    tuple of list of Study
        The studies in order; the missing DEM runs (empty with ``dem_runs``).
    """
    table = writers()
    writer = table[target]
    needed = {writer.name}
    missing: dict[str, Study] = {}
    pending = [writer]
    while pending:
        study = pending.pop()
        for path in study.inputs:
            upstream = table.get(path)
            if upstream is None or upstream.name in needed:
                continue
            if upstream.dem_run:
                if not (ROOT / path).exists():
                    missing[upstream.name] = upstream
                continue
            if not only:
                needed.add(upstream.name)
                pending.append(upstream)
    if dem_runs:
        needed |= set(missing)
        missing = {}
    return [study for study in study_order() if study.name in needed], list(missing.values())


def print_plan() -> None:
    """``--list``: the studies in order with their outputs, inputs and run times; the planned files not there; the orphans (last)."""
    deps = dependencies()
    order = study_order()
    print("Study order (each after the studies it reads; `python validation/run_all.py FILE` rebuilds FILE).")
    print("\n## DEM runs (LAMMPS; inputs, rebuilt only with --dem-runs)\n")
    for study in (s for s in order if s.dem_run):
        missing = "" if all((ROOT / p).exists() for p in study.outputs) else "  [MISSING]"
        print(f"- {study.name}: `{study.shell()}` — {study.runtime}{missing}")
    print("\n## Studies\n")
    for k, study in enumerate((s for s in order if not s.dem_run), start=1):
        after = sorted(name for name in deps[study.name] if not name.startswith("run "))
        runs = sorted(name.removeprefix("run ") for name in deps[study.name] if name.startswith("run "))
        print(f"{k}. {study.name}: `{study.shell()}` — measured: {study.runtime}")
        if after:
            print(f"   after: {', '.join(after)}")
        if runs:
            print(f"   DEM runs: {', '.join(runs)}")
        reads = [p for p in study.inputs if not p.startswith(f"{RUNS}/")]
        if reads:
            print(f"   reads: {', '.join(reads)}")
        print(f"   writes: {', '.join(study.outputs)}")
    absent = [path for path in writers() if path.startswith(f"{RESULTS}/") and not (ROOT / path).exists()]
    if absent:
        print("\n## Planned but not in validation/results/\n")
        print("\n".join(f"- {path}" for path in absent))
    lost = orphans()
    print("\n## Orphans (in validation/results/, written by no script)\n")
    for path in lost:
        print(f"- {path}: {KNOWN_ORPHANS.get(path, 'unknown origin')}")
    if not lost:
        print("(none)")


def run(studies: list[Study], *, dry_run: bool = False) -> None:
    """Run ``studies`` in order from the repository root, with progress; stop at the first failure."""
    total = len(studies)
    start = time.perf_counter()
    for k, study in enumerate(studies, start=1):
        print(f"[{k}/{total}] {study.name}: {study.shell()}   (measured: {study.runtime})", flush=True)
        if dry_run:
            continue
        began = time.perf_counter()
        code = subprocess.call([sys.executable, *study.command], cwd=ROOT)
        print(f"[{k}/{total}] {study.name}: exit {code} after {time.perf_counter() - began:.0f} s", flush=True)
        if code:
            raise SystemExit(f"run_all.py: {study.name} failed (exit {code}); stopped before {total - k} more")
    if not dry_run:
        print(f"done: {total} studies in {time.perf_counter() - start:.0f} s")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("results", nargs="*", help="result files to rebuild (validation/results/X, results/X or X)")
    parser.add_argument("--list", action="store_true", help="print the plan and the orphans, run nothing")
    parser.add_argument("--dry-run", action="store_true", help="print the commands in order, run nothing")
    parser.add_argument("--only", action="store_true", help="only the scripts that write the files, on the stored inputs")
    parser.add_argument("--dem-runs", action="store_true", help="also run the missing LAMMPS runs (hours)")
    args = parser.parse_args(argv)
    if args.list:
        print_plan()
        return
    if not args.results:
        parser.error("name a result file, or --list")
    targets = [resolve(name) for name in args.results]
    needed: set[str] = set()
    missing: dict[str, Study] = {}
    for target in targets:
        studies, absent = plan(target, only=args.only, dem_runs=args.dem_runs)
        needed |= {study.name for study in studies}
        missing |= {study.name: study for study in absent}
    if missing and not args.dry_run:
        commands = "\n  ".join(study.shell() for study in missing.values())
        raise SystemExit(f"run_all.py: missing DEM runs (LAMMPS; run them, or pass --dem-runs):\n  {commands}")
    for study in missing.values():
        print(f"missing DEM run (not run without --dem-runs): {study.shell()}")
    run([study for study in study_order() if study.name in needed], dry_run=args.dry_run)


if __name__ == "__main__":
    main()
