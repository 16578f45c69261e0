"""Finite-volume operator: Scharfetter–Gummel face fluxes and the sparse generator."""

from popbal.operator.scharfetter_gummel import bernoulli, face_coefficients
from popbal.operator.transport import IntruderTransport, TransferRates

__all__ = ["IntruderTransport", "TransferRates", "bernoulli", "face_coefficients"]
