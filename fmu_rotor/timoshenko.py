"""Timoshenko beam element for lateral rotor vibration (4 DOF per node).

Element after Nelson (1980), "A finite rotating shaft element using Timoshenko
beam theory", and Friswell, Penny, Garvey, Lees, *Dynamics of Rotating Machines*
(2010), ch. 5: cubic shape functions that include shear deformation through

    phi = 12 E I / (kappa G A L^2),

consistent translational mass, rotary inertia and the gyroscopic matrix.

Node DOFs (global order used everywhere in this package)::

    [x, y, theta_x, theta_y]   (m, m, rad, rad)

The shaft spins about +z, positive rotation turns x toward y.  For small
rotations the axis slopes are dx/dz = +theta_y and dy/dz = -theta_x.
Internally each bending plane is written with (displacement, slope) pairs:
plane xz uses (x, theta_y), plane yz uses (y, -theta_x); both share the
classical planar Timoshenko matrices below.

The equations of motion are ``M qdd + (C + Omega G) qd + K q = f`` with the
skew-symmetric ``G`` returned here (Omega in rad/s).
"""
from __future__ import annotations

import math

import numpy as np

# index of (plane-xz disp, slope, plane-yz disp, slope) for node a and b in the
# 8-vector [x1, y1, tx1, ty1, x2, y2, tx2, ty2]
_XZ = np.array([0, 3, 4, 7])  # x1, ty1, x2, ty2
_YZ = np.array([1, 2, 5, 6])  # y1, tx1, y2, tx2 (slope of yz plane = -theta_x)
_YZ_SIGN = np.array([1.0, -1.0, 1.0, -1.0])


def cowper_shear_coefficient(poisson: float, inner_diameter: float, outer_diameter: float) -> float:
    """Cowper (1966) shear coefficient of a hollow circular section.

    kappa = 6 (1+nu) (1+m^2)^2 / ((7+6 nu)(1+m^2)^2 + (20+12 nu) m^2),  m = d_i/d_o.
    Solid section: 6(1+nu)/(7+6nu), 0.886 for nu = 0.3 (same formula as ROSS).
    """
    if outer_diameter <= 0.0:
        raise ValueError(f"outer diameter must be > 0 m, got {outer_diameter}")
    m = inner_diameter / outer_diameter
    m2 = m * m
    a = (1.0 + m2) ** 2
    return 6.0 * (1.0 + poisson) * a / ((7.0 + 6.0 * poisson) * a + (20.0 + 12.0 * poisson) * m2)


def section_properties(outer_diameter: float, inner_diameter: float = 0.0) -> tuple[float, float]:
    """Area A [m^2] and diametral second moment I [m^4] of a hollow circle."""
    if not (outer_diameter > 0.0) or not (0.0 <= inner_diameter < outer_diameter):
        raise ValueError(
            f"need 0 <= inner_diameter < outer_diameter, got {inner_diameter} and {outer_diameter} m"
        )
    area = math.pi / 4.0 * (outer_diameter**2 - inner_diameter**2)
    inertia = math.pi / 64.0 * (outer_diameter**4 - inner_diameter**4)
    return area, inertia


def _planar(length, E, G, rho, area, inertia, kappa):
    """Planar 4x4 (disp1, slope1, disp2, slope2) Timoshenko matrices K, M_t, M_r."""
    L = length
    if G > 0.0 and math.isfinite(G):
        phi = 12.0 * E * inertia / (kappa * G * area * L * L)
    else:  # G = inf -> Euler-Bernoulli
        phi = 0.0
    L2 = L * L
    kf = E * inertia / ((1.0 + phi) * L**3)
    K = kf * np.array(
        [
            [12.0, 6.0 * L, -12.0, 6.0 * L],
            [6.0 * L, (4.0 + phi) * L2, -6.0 * L, (2.0 - phi) * L2],
            [-12.0, -6.0 * L, 12.0, -6.0 * L],
            [6.0 * L, (2.0 - phi) * L2, -6.0 * L, (4.0 + phi) * L2],
        ]
    )
    p2 = phi * phi
    m1 = 13.0 / 35.0 + 7.0 * phi / 10.0 + p2 / 3.0
    m2 = 11.0 / 210.0 + 11.0 * phi / 120.0 + p2 / 24.0
    m3 = 9.0 / 70.0 + 3.0 * phi / 10.0 + p2 / 6.0
    m4 = 13.0 / 420.0 + 3.0 * phi / 40.0 + p2 / 24.0
    m5 = 1.0 / 105.0 + phi / 60.0 + p2 / 120.0
    m6 = 1.0 / 140.0 + phi / 60.0 + p2 / 120.0
    Mt = rho * area * L / (1.0 + phi) ** 2 * np.array(
        [
            [m1, m2 * L, m3, -m4 * L],
            [m2 * L, m5 * L2, m4 * L, -m6 * L2],
            [m3, m4 * L, m1, -m2 * L],
            [-m4 * L, -m6 * L2, -m2 * L, m5 * L2],
        ]
    )
    r7 = 6.0 / 5.0
    r8 = 1.0 / 10.0 - phi / 2.0
    r9 = 2.0 / 15.0 + phi / 6.0 + p2 / 3.0
    r10 = 1.0 / 30.0 + phi / 6.0 - p2 / 6.0
    Mr = rho * inertia / ((1.0 + phi) ** 2 * L) * np.array(
        [
            [r7, r8 * L, -r7, r8 * L],
            [r8 * L, r9 * L2, -r8 * L, -r10 * L2],
            [-r7, -r8 * L, r7, -r8 * L],
            [r8 * L, -r10 * L2, -r8 * L, r9 * L2],
        ]
    )
    return K, Mt, Mr


def element_matrices(length, E, G, rho, outer_diameter, inner_diameter=0.0):
    """8x8 element matrices (M, K, G) of a rotating hollow Timoshenko shaft element.

    length [m], E, G [Pa], rho [kg/m^3], diameters [m].  DOFs
    [x1, y1, tx1, ty1, x2, y2, tx2, ty2].  ``G`` multiplies the spin speed
    Omega [rad/s].  The gyroscopic matrix follows from the spin kinetic energy
    T_spin = Omega * integral(2 rho I * dtheta_x/dt * theta_y dz) (polar inertia per
    length 2 rho I): in plane coordinates G = [[0, 2 Mr], [-2 Mr, 0]] where Mr is
    the planar rotary-inertia matrix of :func:`_planar` (Nelson 1980: the gyroscopic matrix
    of the Timoshenko element is twice its rotary-inertia matrix, coupled across the planes).
    """
    for name, val in (("length", length), ("E", E)):
        if not (val > 0.0 and math.isfinite(val)):
            raise ValueError(f"element {name} must be finite and > 0, got {val}")
    if not (G > 0.0):
        raise ValueError(f"shear modulus G must be > 0 Pa, got {G}")
    if not (rho >= 0.0 and math.isfinite(rho)):
        raise ValueError(f"density rho must be finite and >= 0 kg/m^3, got {rho}")
    area, inertia = section_properties(outer_diameter, inner_diameter)
    nu = E / (2.0 * G) - 1.0 if math.isfinite(G) else 0.3
    kappa = cowper_shear_coefficient(nu, inner_diameter, outer_diameter)
    Kp, Mt, Mr = _planar(length, E, G, rho, area, inertia, kappa)
    Mp = Mt + Mr
    # scatter the planar matrices into the 8x8 physical DOFs
    M = np.zeros((8, 8))
    K = np.zeros((8, 8))
    Gy = np.zeros((8, 8))
    s = _YZ_SIGN
    M[np.ix_(_XZ, _XZ)] = Mp
    K[np.ix_(_XZ, _XZ)] = Kp
    M[np.ix_(_YZ, _YZ)] = s[:, None] * Mp * s[None, :]
    K[np.ix_(_YZ, _YZ)] = s[:, None] * Kp * s[None, :]
    # plane equations: xz: ... + 2 Omega Mr qd_yz ; yz: ... - 2 Omega Mr qd_xz,
    # with q_yz = s * q_phys(_YZ); the yz equation is also multiplied by s.
    Gxy = 2.0 * Mr * s[None, :]
    Gy[np.ix_(_XZ, _YZ)] = Gxy
    Gy[np.ix_(_YZ, _XZ)] = -Gxy.T
    return M, K, Gy


def disk_matrices(mass, Id, Ip):
    """4x4 (M, G) of a rigid disk at a node: diag(m, m, Id, Id), gyroscopic Ip.

    Equations of a rigid disk (Friswell et al. 2010, ch. 5): Id thdd_x + Omega Ip thd_y = M_x,
    Id thdd_y - Omega Ip thd_x = M_y.  mass [kg], Id, Ip [kg m^2].
    """
    M = np.diag([mass, mass, Id, Id]).astype(float)
    G = np.zeros((4, 4))
    G[2, 3] = Ip
    G[3, 2] = -Ip
    return M, G
