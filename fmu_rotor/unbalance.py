"""Unbalance forces with angular acceleration ([Bin], eq. 7-8).

A point unbalance m e [kg m] at angle phi + beta in the rotating shaft (phi
measured from +x toward +y, rotation about +z) sits at
r = e (cos(phi+beta), sin(phi+beta)).  Its inertia reaction on the shaft is
-m r'' which gives

    F_x = m e (phidot^2 cos(phi+beta) + phiddot sin(phi+beta))
    F_y = m e (phidot^2 sin(phi+beta) - phiddot cos(phi+beta))

exactly the signs of [Bin] eq. (7)-(8) (there with beta = 0).  The file
gives m e in g mm: 1 g mm = 1e-6 kg m.  The whirl of the shaft centre itself is
neglected in r'' (e is much smaller than the orbit scale of the shaft inertia).
"""
from __future__ import annotations

import numpy as np


def unbalance_forces(me_kg_m, beta_rad, phi, phidot, phiddot, out=None):
    """Forces (n_unb, 2) [N] for arrays me [kg m], beta [rad] at angle phi [rad],
    speed phidot [rad/s] and acceleration phiddot [rad/s^2]."""
    me = np.asarray(me_kg_m, dtype=float)
    a = phi + np.asarray(beta_rad, dtype=float)
    c, s = np.cos(a), np.sin(a)
    if out is None:
        out = np.empty((me.size, 2))
    out[:, 0] = me * (phidot * phidot * c + phiddot * s)
    out[:, 1] = me * (phidot * phidot * s - phiddot * c)
    return out
