"""Viscosity-temperature law of the oil."""
from __future__ import annotations

import math


def vogel_viscosity(temperature: float, a: float, b: float, c: float) -> float:
    """Vogel's law ``eta = a exp(b / (T - c))`` [Pa s], T and c in K.

    Raises ValueError for a temperature that is not finite or not above c (where the law has
    its pole)."""
    if not math.isfinite(temperature):
        raise ValueError(f"oil temperature must be finite, got {temperature}")
    if temperature <= c + 1.0:
        raise ValueError(f"oil temperature {temperature} K is at or below the Vogel constant "
                         f"c = {c} K (+1 K): the viscosity law is not valid there")
    exponent = b / (temperature - c)
    if exponent > 700.0:
        raise ValueError(f"oil temperature {temperature} K is too close to the Vogel constant "
                         f"c = {c} K: the viscosity a exp(b / (T - c)) overflows")
    eta = a * math.exp(exponent)
    if not (math.isfinite(eta) and eta > 0.0):
        raise ValueError(f"Vogel viscosity {eta} Pa s at {temperature} K is not a positive number")
    return eta
