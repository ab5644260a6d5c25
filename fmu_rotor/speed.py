"""Shaft speed: run-up profile with constant acceleration, or external input.

Profile (all in rad/s, s): hold ``w0`` until ``t_s``, ramp at the constant
acceleration ``a = (w1 - w0) / T`` for the ramp time ``T``, then hold ``w1``::

    omega(t) = w0                       t <= t_s
             = w0 + a (t - t_s)         t_s < t < t_s + T
             = w1                       t >= t_s + T

The angle is the exact integral ``Phi(t) = int_0^t omega``; the core reports
``phi(t) = Phi(t) - Phi(t0)`` so that ``phi = 0`` at reset.  The angular
acceleration over a step [t, t+h] is taken as the step mean
``(omega(t+h) - omega(t)) / h``, which is exact inside the ramp and smooths
the two kinks.

External input (``speed_source = "input"``): the speed given for a step is the
speed at its end; the angle integrates it with the trapezoidal rule
``phi += h (omega_n + omega_{n+1}) / 2`` and the acceleration is
``(omega_{n+1} - omega_n) / h``.  The first input after a reset only sets the
speed (no jump, zero acceleration).  ``"omega_in"`` is another name of ``"input"``.

Torque balance (``speed_source = "torque"``): fmu_rotor/torque.py.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

#: The shaft speed sources of the rotor core and FMU: the run-up profile, the ``omega_in`` input
#: ("input"; "omega_in" is another name of it) and the torque balance (fmu_rotor/torque.py).
SPEED_SOURCES = ("profile", "input", "omega_in", "torque")
#: other names of a speed source -> its name in the core
SPEED_SOURCE_ALIASES = {"omega_in": "input"}


@dataclass(frozen=True)
class RunUpProfile:
    start_speed: float = 0.0  # rad/s
    end_speed: float = 0.0  # rad/s
    ramp_time: float = 0.0  # s
    start_time: float = 0.0  # s

    def __post_init__(self):
        for k in ("start_speed", "end_speed", "ramp_time", "start_time"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"run-up profile {k} must be a finite number, got {v!r}")
        if self.ramp_time < 0.0 or self.start_time < 0.0:
            raise ValueError("run-up profile ramp_time and start_time must be >= 0 s")
        if self.ramp_time == 0.0 and self.end_speed != self.start_speed:
            raise ValueError("run-up profile: end_speed != start_speed needs ramp_time > 0 s")

    @classmethod
    def from_speed(cls, speed) -> "RunUpProfile":
        return cls(speed.start_speed, speed.end_speed, speed.ramp_time, speed.start_time)

    @property
    def acceleration(self) -> float:
        """rad/s^2 during the ramp."""
        return 0.0 if self.ramp_time == 0.0 else (self.end_speed - self.start_speed) / self.ramp_time

    def omega(self, t: float) -> float:
        ts, T = self.start_time, self.ramp_time
        if t <= ts:
            return self.start_speed
        if t >= ts + T:
            return self.end_speed
        return self.start_speed + self.acceleration * (t - ts)

    def angle(self, t: float) -> float:
        """Phi(t) = integral of omega from 0 to t [rad] (t may be negative)."""
        ts, T, w0, w1 = self.start_time, self.ramp_time, self.start_speed, self.end_speed
        if t <= ts:
            return w0 * t
        if t <= ts + T:
            tau = t - ts
            return w0 * t + 0.5 * self.acceleration * tau * tau
        return w0 * ts + 0.5 * (w0 + w1) * T + w1 * (t - ts - T)
