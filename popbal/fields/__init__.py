"""Kinematic fields: grids, the bulk velocity and kinetic stress, the default perpetual avalanche."""

from popbal.fields.default import default_field, default_field_path
from popbal.fields.grid import RectilinearGrid
from popbal.fields.kinematic import KinematicField
from popbal.fields.perpetual_avalanche import PerpetualAvalancheParameters, perpetual_avalanche
from popbal.fields.projection import ProjectionReport, project_divergence_free

__all__ = [
    "KinematicField",
    "PerpetualAvalancheParameters",
    "ProjectionReport",
    "RectilinearGrid",
    "default_field",
    "default_field_path",
    "perpetual_avalanche",
    "project_divergence_free",
]
