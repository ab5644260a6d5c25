"""The one place that maps the system's speed source to the rotor core and the FMU's inputs.

A speed source names (a) the ``speed_source`` the rotor core is built with, (b) the FMU inputs
it adds, as (name, unit, display unit, description), and (c) how the value of those inputs at
the end of a host step becomes the rotor core's ``omega_in`` on each sub-step.

* ``profile``: the run-up profile of the rotor parameters ``speed.*`` (baked in at export); no
  input.
* ``input``: input ``omega_in`` [rad/s], the shaft speed at the end of the host step; over the
  sub-steps the speed is linear in time from the speed at the step start (on the first step:
  the value of ``omega_in`` at initialization).
* ``torque``: the torque balance of the rotor core (docs/rotor_model.md, "Speed"), from the
  rotor parameter ``speed.start_speed``; inputs ``turbine.torque`` and ``compressor.torque``
  [N m] (the compressor's load torque counted positive), the torques at the end of the host
  step, linear in time over the sub-steps from their values at the step start (on the first
  step: the values at initialization), like ``omega_in``; each sub-step holds the value at its
  end (:func:`substep_torques`), with the bearings' ``journal.torque`` of the sub-step start.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SpeedSource:
    name: str                 # the rotor parameter ``speed_source``
    rotor_speed_source: str   # what RotorCore(speed_source=...) takes
    inputs: tuple             # FMU inputs: (name, unit, display unit, description, start)


SPEED_SOURCES = {
    "profile": SpeedSource("profile", "profile", ()),
    "input": SpeedSource("input", "input", (
        ("omega_in", "rad/s", "rpm",
         "shaft speed at the end of the host step (linear in time over the sub-steps from the speed "
         "at the step start)", 0.0),)),
    "torque": SpeedSource("torque", "torque", (
        ("turbine.torque", "N.m", None,
         "turbine drive torque on the shaft (positive: accelerating) at the end of the host step, "
         "linear in time over the sub-steps from its value at the step start", 0.0),
        ("compressor.torque", "N.m", None,
         "compressor load torque on the shaft, counted positive when it brakes, at the end of the host "
         "step, linear in time over the sub-steps from its value at the step start", 0.0))),
}
#: speed sources the rotor will have and what is missing for them here (none at present)
PLANNED = {}


def speed_source(name: str) -> SpeedSource:
    """The :class:`SpeedSource` of the rotor parameter ``speed_source``; ValueError names it."""
    if name in SPEED_SOURCES:
        return SPEED_SOURCES[name]
    if name in PLANNED:
        raise ValueError(f"speed_source = {name!r} is not supported by the Turbocharger FMU yet "
                         f"(missing: {PLANNED[name]})")
    raise ValueError(f"speed_source must be one of {tuple(SPEED_SOURCES)}, got {name!r}")


def substep_speeds(source: SpeedSource, values, omega_start, n: int, fractions) -> list:
    """The rotor core's ``omega_in`` for each of the ``n`` sub-steps of a host step.

    ``values``: the source's input values at the end of the host step (in :attr:`inputs`
    order); ``omega_start``: the speed at the step start (the input's value at initialization on
    the first step; None: unknown, the speed is then held at the input); ``fractions``: the end time of each sub-step as a
    fraction of the host step. Returns ``[None] * n`` for sources without speed input."""
    if source.rotor_speed_source in ("profile", "torque"):
        return [None] * n
    w1 = float(values[0])
    w0 = w1 if omega_start is None else float(omega_start)
    return [w0 + (w1 - w0) * f for f in fractions]


def substep_torques(source: SpeedSource, values, start, fractions) -> list:
    """(turbine, compressor) torques [N m] of each sub-step of a host step (``torque`` source).

    ``values``: the two inputs at the end of the host step; ``start``: their values at the step
    start (None: unknown, held at the inputs); ``fractions`` as in :func:`substep_speeds`. Each
    sub-step holds the linear interpolation at its end. Returns ``[None] * n`` for other sources."""
    if source.rotor_speed_source != "torque":
        return [None] * len(fractions)
    t1, c1 = float(values[0]), float(values[1])
    t0, c0 = (t1, c1) if start is None else (float(start[0]), float(start[1]))
    return [(t0 + (t1 - t0) * f, c0 + (c1 - c0) * f) for f in fractions]
