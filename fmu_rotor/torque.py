"""Shaft speed from the torque balance (``speed_source = "torque"``, docs/rotor_model.md "Speed").

The rotor turns as one rigid body about its axis (torsion is not modelled)::

    J_p dOmega/dt = T_turbine - T_compressor + sum_s T_s

* ``J_p`` [kg m^2]: the rotor's polar moment of inertia, :func:`polar_inertia`;
* ``T_turbine`` [N m]: the drive torque on the shaft (positive: accelerating);
* ``T_compressor`` [N m]: the compressor's load torque, counted positive when it brakes;
* ``T_s`` [N m]: the torque of bearing station s's inner film ON the journal, about +z (the
  bearing FMU's ``journal.torque``, fmu_bearing/bearing_params.py: negative while the journal
  turns faster than the ring, i.e. braking). The rotor's ``bearing_friction.torque`` output is
  the braking torque ``-sum_s T_s`` and ``bearing_friction.power`` that times Omega [W].

Over a step [t_n, t_n + h] every torque is held at the value given for the step (the turbine
and compressor torques as the host set them; the bearing torques as the master delivers them,
the bearings' outputs at the step start). The speed is then exactly linear in time and the
angle exactly quadratic::

    Omega_{n+1} = Omega_n + h T_net / J_p,      phi_{n+1} = phi_n + h (Omega_n + Omega_{n+1}) / 2

which is what the Newmark step assumes of the speed (linear over the step, angular
acceleration (Omega_{n+1} - Omega_n) / h in the unbalance forces): the speed and the lateral
dynamics advance consistently, exactly for torques that are constant over the step.
"""
from __future__ import annotations

import math

from .rotor_file import RotorDefinition


def polar_inertia(definition: RotorDefinition) -> float:
    """J_p [kg m^2] = sum over shaft elements of rho (pi/32)(D_o^4 - D_i^4) L + sum of the disks' Ip.

    Point masses act on x and y only (no polar inertia); the rotor's bearings add none."""
    sh = definition.shaft
    jp = 0.0
    for e in range(sh.n_elements):
        rho = definition.materials[sh.material[e]].rho
        length = sh.nodes[e + 1] - sh.nodes[e]
        jp += rho * math.pi / 32.0 * (sh.outer_diameter[e] ** 4 - sh.inner_diameter[e] ** 4) * length
    for d in definition.disks:
        jp += d.Ip
    return jp


def check_torque(value, name: str) -> float:
    """A torque input as a float; a non-finite or non-numeric value is a ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite torque in N m, got {value!r}")
    return float(value)


def speed_step(omega0: float, phi0: float, h: float, net_torque: float, jp: float) -> tuple[float, float]:
    """(Omega_{n+1}, phi_{n+1}) after a step of h [s] with ``net_torque`` [N m] held (module doc)."""
    w1 = omega0 + h * net_torque / jp
    return w1, phi0 + 0.5 * h * (omega0 + w1)
