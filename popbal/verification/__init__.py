"""Exact solutions for verification: fields whose steady states are known in closed form.

:mod:`~popbal.verification.fields` builds them (a column at rest, a closed rotating cell),
:mod:`~popbal.verification.states` gives their exact intruder densities and
:mod:`~popbal.verification.orders` the observed order of a convergence study. The exact
zero-flux states of a mixture in the column are :mod:`popbal.mixture.column`.
"""

from popbal.verification.fields import column_field, rotating_cell_field, rotating_cell_pressure
from popbal.verification.orders import observed_order
from popbal.verification.states import exact_intruder_density, power_law_density, power_law_exponent

__all__ = [
    "column_field",
    "exact_intruder_density",
    "observed_order",
    "power_law_density",
    "power_law_exponent",
    "rotating_cell_field",
    "rotating_cell_pressure",
]
