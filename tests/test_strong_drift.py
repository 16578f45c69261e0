"""A drift that overwhelms diffusion: a clear error from the steady solve, and fits that step around it."""

from __future__ import annotations

import numpy as np
import pytest
from analytic import LOWER

from popbal import fit_drag_rate, steady_intruder
from popbal.cli import main
from popbal.io import save_field
from popbal.numerics.stationary import IllConditionedSteadyState
from popbal.verification import column_field


def strong_gradient_column():
    return column_field(lambda z: 1e-3 * np.exp(-z / 0.01), 40)


def test_underflowing_fluxes_raise_a_clear_error():
    field = strong_gradient_column()
    with pytest.raises(IllConditionedSteadyState, match="Péclet number .* raise tau, raise c"):
        steady_intruder(field, 4.0, c=1e-3, tau=1e-4, resolution="field", scheme="exponential_fitting", segregation=LOWER)


def test_command_line_reports_the_ill_conditioned_solve_in_one_line(tmp_path, capsys):
    # the CLI turns ValueErrors into one line: the error must be one, and nothing may be written
    path = save_field(strong_gradient_column(), tmp_path / "column.vtu")
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exit_info:
        main(
            [
                "steady",
                "--field",
                str(path),
                "--ratio",
                "4",
                "--c",
                "1e-3",
                "--tau",
                "1e-4",
                "--resolution",
                "field",
                "--out",
                str(out),
                "--segregation",
                LOWER.name,
            ]
        )
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.count("\n") == 1
    assert err.startswith("popbal steady: error: the steady system is singular") and "Péclet number" in err
    assert not out.exists()


def test_fit_treats_ill_conditioned_points_as_infinite_misfit():
    field = strong_gradient_column()
    truth = steady_intruder(field, 2.0, c=50.0, tau=1e-2, resolution="field", scheme="exponential_fitting", segregation=LOWER).density
    counts = np.round(1e5 * truth * field.grid.cell_area / field.grid.integrate(truth))
    with pytest.raises(IllConditionedSteadyState):
        # the search's low end
        steady_intruder(field, 2.0, c=1e-3, tau=1e-2, resolution="field", scheme="exponential_fitting", segregation=LOWER)
    fit = fit_drag_rate(field, 2.0, counts, c_bounds=(1e-3, 1e3), tau=1e-2, n_bootstrap=0, resolution="field", segregation=LOWER)
    assert fit.c == pytest.approx(50.0, rel=0.05)
    assert np.isinf(fit.misfit_grid[0]).all() and np.isfinite(fit.misfit)
