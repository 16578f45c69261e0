"""The paper's Lagrangian reference: random-walking intruder markers and finite-time Lyapunov exponents.

:func:`lagrangian_intruder` advances markers with cubic-convolution fields and
RK4 (noise schemes ``paper`` ↔ Eulerian ``ito`` and ``consistent`` ↔ ``fick``);
:func:`ftle` computes the FTLE map of the intruder drift (the paper's fig. 4).
"""

from popbal.lagrangian.comparison import bin_edges, bin_probabilities, marker_l1, systematic_l2
from popbal.lagrangian.ftle import FTLEField, cauchy_green_ftle, flow_map_ftle, ftle
from popbal.lagrangian.markers import (
    MATCHED_CLOSURE,
    NOISE_SCHEMES,
    LagrangianIntruder,
    lagrangian_intruder,
)
from popbal.lagrangian.tables import MarkerTables

__all__ = [
    "MATCHED_CLOSURE",
    "NOISE_SCHEMES",
    "FTLEField",
    "LagrangianIntruder",
    "MarkerTables",
    "bin_edges",
    "bin_probabilities",
    "cauchy_green_ftle",
    "flow_map_ftle",
    "ftle",
    "lagrangian_intruder",
    "marker_l1",
    "systematic_l2",
]
