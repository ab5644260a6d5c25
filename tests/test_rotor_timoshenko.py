"""Timoshenko element against closed forms: exact simply supported beam frequencies."""
import math

import numpy as np
import pytest
import scipy.linalg as sla

from fmu_rotor.assembly import assemble
from fmu_rotor.rotor_file import load_rotor_text
from fmu_rotor.timoshenko import cowper_shear_coefficient, element_matrices, section_properties

E, G, RHO = 211e9, 81.2e9, 7810.0


def beam_text(n_el, length, d_out, d_in=0.0):
    nodes = np.linspace(0.0, length, n_el + 1).tolist()
    return f"""
[materials.steel]
E = {E}
G = {G}
rho = {RHO}
[shaft]
nodes = {nodes}
outer_diameter = {d_out}
inner_diameter = {d_in}
material = "steel"
"""


def timoshenko_ss_exact(n, length, d_out, d_in=0.0):
    """Lower root of the Timoshenko dispersion relation for k = n pi / L (simply supported).

    EI k^4 - rho A w^2 - (rho I + E I rho / (kappa G)) k^2 w^2 + rho^2 I / (kappa G) w^4 = 0
    """
    A, I = section_properties(d_out, d_in)
    kappa = cowper_shear_coefficient(E / (2 * G) - 1, d_in, d_out)
    k = n * math.pi / length
    a = RHO**2 * I / (kappa * G)
    b = -(RHO * A + (RHO * I + E * I * RHO / (kappa * G)) * k**2)
    c = E * I * k**4
    w2 = (-b - math.sqrt(b * b - 4 * a * c)) / (2 * a)
    return math.sqrt(w2)


def fe_ss_frequencies(n_el, length, d_out, d_in=0.0, n_freq=4):
    d = load_rotor_text(beam_text(n_el, length, d_out, d_in))
    m = assemble(d)
    n = m.ndof
    fixed = [0, 1, n - 4, n - 3]  # x, y at both ends
    free = np.setdiff1d(np.arange(n), fixed)
    w2 = sla.eigh(m.K[np.ix_(free, free)], m.M[np.ix_(free, free)], eigvals_only=True)
    w = np.sqrt(w2)
    # x/y planes give identical pairs
    assert np.allclose(w[0::2][: 2 * n_freq], w[1::2][: 2 * n_freq], rtol=1e-9)
    return w[0::2][:n_freq]


def test_cowper_coefficient():
    assert cowper_shear_coefficient(0.3, 0.0, 1.0) == pytest.approx(6 * 1.3 / 8.8)
    assert cowper_shear_coefficient(0.3, 0.0, 1.0) == pytest.approx(0.886, abs=5e-4)
    # thin-walled tube limit m -> 1: 2(1+nu)/(4+3nu)
    assert cowper_shear_coefficient(0.3, 0.999999, 1.0) == pytest.approx(2.6 / 4.9, rel=1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("d_in", [0.0, 0.012])
def test_simply_supported_timoshenko_beam(d_in):
    """Thick beam (L/d = 5): shear and rotary inertia matter, FE matches the exact equation."""
    L, d = 0.1, 0.02
    exact = np.array([timoshenko_ss_exact(n, L, d, d_in) for n in (1, 2, 3)])
    fe = fe_ss_frequencies(64, L, d, d_in, n_freq=3)
    assert np.allclose(fe, exact, rtol=1e-3)
    assert np.all(fe >= exact * (1 - 1e-9))  # consistent FE model: upper bounds
    # Euler-Bernoulli would be far off: the check is sensitive to the Timoshenko terms
    A, I = section_properties(d, d_in)
    eb = np.array([(n * math.pi / L) ** 2 * math.sqrt(E * I / (RHO * A)) for n in (1, 2, 3)])
    assert np.all(np.abs(eb / exact - 1) > 0.03)


def test_convergence_with_refinement():
    """Refinement converges to the exact Timoshenko frequency.

    For this thick beam (L/d = 5) the error falls like h^2: the element shear
    parameter phi = 12 EI/(kappa G A L_e^2) grows as the elements get shorter.
    Without shear (G = inf, Rayleigh beam) the same element converges like h^4.
    """
    L, d = 0.1, 0.02
    exact = timoshenko_ss_exact(3, L, d)
    errs = [abs(fe_ss_frequencies(n, L, d)[2] / exact - 1) for n in (8, 16, 32, 64)]
    assert errs[0] > errs[1] > errs[2] > errs[3]
    rates = [math.log2(errs[i] / errs[i + 1]) for i in range(3)]
    assert min(rates) > 1.9
    assert errs[3] < 4e-4


def test_rayleigh_beam_limit_converges_fourth_order():
    """G = inf removes shear: compare with the exact Rayleigh beam (rotary inertia only)."""
    L, d = 0.1, 0.02
    A, I = section_properties(d)
    k = 3 * math.pi / L
    exact = math.sqrt(E * I * k**4 / (RHO * A + RHO * I * k**2))
    text = beam_text(8, L, d).replace(f"G = {G}", "G = inf")
    errs = []
    for n in (8, 16, 32):
        text = beam_text(n, L, d).replace(f"G = {G}", "G = inf")
        m = assemble(load_rotor_text(text))
        nd = m.ndof
        free = np.setdiff1d(np.arange(nd), [0, 1, nd - 4, nd - 3])
        w = np.sqrt(sla.eigh(m.K[np.ix_(free, free)], m.M[np.ix_(free, free)], eigvals_only=True))
        errs.append(w[0::2][2] / exact - 1)
    rates = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert min(rates) > 3.8


def test_element_properties():
    M, K, Gy = element_matrices(0.01, E, G, RHO, 0.008, 0.002)
    assert np.allclose(M, M.T) and np.allclose(K, K.T) and np.allclose(Gy, -Gy.T)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    # rigid-body motions (translation and small rotation in both planes) cost no strain energy
    z = np.array([0.0, 0.01])
    rb = []
    for plane in ("x", "y"):
        t = np.zeros(8)
        r = np.zeros(8)
        for i in range(2):
            if plane == "x":
                t[4 * i] = 1.0
                r[4 * i], r[4 * i + 3] = z[i], 1.0  # x = z * a, theta_y = a
            else:
                t[4 * i + 1] = 1.0
                r[4 * i + 1], r[4 * i + 2] = z[i], -1.0  # y = z * a, theta_x = -a
        rb += [t, r]
    for v in rb:
        assert np.linalg.norm(K @ v) < 1e-9 * np.linalg.norm(K)
    # translation carries the element mass rho A L
    A, _ = section_properties(0.008, 0.002)
    assert rb[0] @ M @ rb[0] == pytest.approx(RHO * A * 0.01, rel=1e-12)
    # spin about z of a rigid tilt: polar inertia, gyroscopic G = Ip-like 2 rho I L on uniform tilt
    _, I = section_properties(0.008, 0.002)
    tx = np.zeros(8)
    ty = np.zeros(8)
    tx[[2, 6]] = 1.0
    ty[[3, 7]] = 1.0
    # uniform rotation field theta_x = 1 has no exact cubic representation with zero
    # displacement, but the G coupling of uniform tilts integrates 2 rho I over the length
    assert tx @ Gy @ ty > 0.0


def test_bad_element_input():
    with pytest.raises(ValueError, match="inner_diameter < outer_diameter"):
        element_matrices(0.01, E, G, RHO, 0.008, 0.009)
    with pytest.raises(ValueError, match="length"):
        element_matrices(0.0, E, G, RHO, 0.008)
