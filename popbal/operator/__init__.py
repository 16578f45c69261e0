"""Finite-volume operator: face-flux schemes, transfer rates and the sparse generator."""

from popbal.operator.scharfetter_gummel import bernoulli, face_coefficients
from popbal.operator.schemes import SCHEMES, CentralDifferencing, ExponentialFitting, FaceData, FaceScheme
from popbal.operator.transport import IntruderTransport, TransferRates

__all__ = [
    "SCHEMES",
    "CentralDifferencing",
    "ExponentialFitting",
    "FaceData",
    "FaceScheme",
    "IntruderTransport",
    "TransferRates",
    "bernoulli",
    "face_coefficients",
]
