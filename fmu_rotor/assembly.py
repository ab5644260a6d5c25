"""Global finite element assembly of the rotor (4 lateral DOF per node).

Global DOF of node i: 4*i + (0, 1, 2, 3) = (x, y, theta_x, theta_y).

``assemble(definition)`` returns a :class:`RotorMatrices` with

* ``M``  mass (shaft elements, disks, point masses)               [kg, kg m^2]
* ``K``  stiffness (shaft elements + [[support]] springs)         [N/m, N, N m]
* ``C``  damping (structural Rayleigh/modal + [[support]] dampers) [N s/m]
* ``G``  gyroscopic matrix, multiplied by the spin speed Omega [rad/s]
* ``Kb``, ``Cb`` the bearing-station coefficients from the file (used by the
  linear analysis only; in time integration the bearing acts from outside)
* ``f_gravity`` consistent gravity load M r g                     [N]

Degrees of freedom without any inertia (e.g. the tilts of a journal on a
massless shaft, ``rho = 0``) are removed by exact static (Guyan) condensation,
``reduce_massless``; they must carry no damping, gyroscopic or bearing terms.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .rotor_file import RotorDefinition
from .timoshenko import disk_matrices, element_matrices

NDOF_NODE = 4


@dataclass
class RotorMatrices:
    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    G: np.ndarray
    Kb: np.ndarray
    Cb: np.ndarray
    f_gravity: np.ndarray
    station_dofs: np.ndarray  # (n_st, 2) global DOF indices of x, y of each bearing station
    n_nodes: int

    @property
    def ndof(self) -> int:
        return self.M.shape[0]


#: Largest dense problem the rotor model builds, in bytes (``FRB_COSIM_MAX_DENSE_GIB`` overrides,
#: in GiB). The model and its solvers are dense: the modal analysis solves a generalized
#: eigenproblem of order 2 * 4 * nodes, which takes about :data:`DENSE_EIG_WORDS` * (8 n)^2 words.
DEFAULT_MAX_DENSE_GIB = 4.0
DENSE_EIG_WORDS = 8


def dense_problem_bytes(n_nodes: int) -> int:
    """Memory of the largest dense array set the model needs for ``n_nodes`` shaft nodes: the
    first-order eigenproblem (A, B, complex vectors, LAPACK workspace)."""
    order = 2 * NDOF_NODE * int(n_nodes)
    return DENSE_EIG_WORDS * 8 * order * order


def check_dense_size(definition: RotorDefinition) -> None:
    """Raise a one-line ValueError naming the rotor file if its model would exceed the dense
    memory limit, before numpy is asked for the arrays."""
    import os

    try:
        limit_gib = float(os.environ.get("FRB_COSIM_MAX_DENSE_GIB", DEFAULT_MAX_DENSE_GIB))
    except ValueError:
        limit_gib = DEFAULT_MAX_DENSE_GIB
    n_nodes = definition.shaft.n_nodes
    need = dense_problem_bytes(n_nodes)
    limit = limit_gib * 2.0 ** 30
    if need > limit:
        n_max = int((limit / (DENSE_EIG_WORDS * 8)) ** 0.5 / (2 * NDOF_NODE))
        raise ValueError(
            f"{definition.source}: [shaft] has {n_nodes} nodes; the dense rotor model would need "
            f"{need / 2.0 ** 30:.1f} GiB (limit {limit_gib:g} GiB, FRB_COSIM_MAX_DENSE_GIB): use at most "
            f"about {n_max} nodes")


def _free_free(definition: RotorDefinition):
    check_dense_size(definition)
    sh = definition.shaft
    n = sh.n_nodes * NDOF_NODE
    M = np.zeros((n, n))
    K = np.zeros((n, n))
    G = np.zeros((n, n))
    for e in range(sh.n_elements):
        mat = definition.materials[sh.material[e]]
        L = sh.nodes[e + 1] - sh.nodes[e]
        Me, Ke, Ge = element_matrices(L, mat.E, mat.G, mat.rho, sh.outer_diameter[e], sh.inner_diameter[e])
        sl = slice(4 * e, 4 * e + 8)
        M[sl, sl] += Me
        K[sl, sl] += Ke
        G[sl, sl] += Ge
    for d in definition.disks:
        Md, Gd = disk_matrices(d.mass, d.Id, d.Ip)
        sl = slice(4 * d.node, 4 * d.node + 4)
        M[sl, sl] += Md
        G[sl, sl] += Gd
    for p in definition.point_masses:
        M[4 * p.node, 4 * p.node] += p.mass
        M[4 * p.node + 1, 4 * p.node + 1] += p.mass
    return M, K, G


def _coeff_blocks(items, n):
    Kc = np.zeros((n, n))
    Cc = np.zeros((n, n))
    for it in items:
        i = np.array([4 * it.node, 4 * it.node + 1])
        Kc[np.ix_(i, i)] += np.array(it.k_matrix(), dtype=float)
        Cc[np.ix_(i, i)] += np.array(it.c_matrix(), dtype=float)
    return Kc, Cc


def structural_damping(definition: RotorDefinition, M, K):
    """Structural damping matrix of the free rotor [N s/m].

    rayleigh: C = alpha M + beta K.
    modal:    C = M Phi diag(2 zeta w_r) Phi^T M over the elastic free-free
              modes (mass-normalised Phi, w_r > 0); rigid-body modes undamped.
    """
    d = definition.damping
    if d.type == "rayleigh":
        return d.alpha * M + d.beta * K
    if d.type == "modal":
        w2, phi = sla.eigh(K, M)
        scale = max(abs(w2).max(), 1.0)
        w = np.sqrt(np.clip(w2, 0.0, None))
        w[w2 < 1e-9 * scale] = 0.0  # rigid-body modes
        Mp = M @ phi
        return Mp @ np.diag(2.0 * d.ratio * w) @ Mp.T
    return np.zeros_like(M)


def assemble(definition: RotorDefinition) -> RotorMatrices:
    """Assemble the full (uncondensed) rotor matrices; see module docstring."""
    M, K, G = _free_free(definition)
    n = M.shape[0]
    massless = _massless_dofs(M)
    keep = ~massless
    if massless.any():
        # structural damping on the condensed inertial model, expanded back
        T = _guyan(K, keep)
        Cs_red = structural_damping(definition, T.T @ M @ T, T.T @ K @ T)
        pinv = np.zeros((keep.sum(), n))
        pinv[:, np.flatnonzero(keep)] = np.eye(keep.sum())
        Cs = pinv.T @ Cs_red @ pinv
    else:
        Cs = structural_damping(definition, M, K)
    Ks, Csup = _coeff_blocks(definition.supports, n)
    Kb, Cb = _coeff_blocks(definition.bearings, n)
    g = np.zeros(n)
    gx, gy = definition.gravity.vector
    r = np.zeros(n)
    r[0::4] = gx
    r[1::4] = gy
    g = M @ r
    st = np.array([[4 * b.node, 4 * b.node + 1] for b in definition.bearings], dtype=np.int64).reshape(-1, 2)
    return RotorMatrices(M=M, K=K + Ks, C=Cs + Csup, G=G, Kb=Kb, Cb=Cb, f_gravity=g,
                         station_dofs=st, n_nodes=definition.shaft.n_nodes)


def _massless_dofs(M):
    d = np.abs(M).sum(axis=1)
    return d <= 1e-14 * max(d.max(), 1e-300)


def _guyan(K, keep):
    """Static condensation basis T (n x n_keep) eliminating the DOFs where keep is False."""
    n = K.shape[0]
    ik = np.flatnonzero(keep)
    ic = np.flatnonzero(~keep)
    T = np.zeros((n, ik.size))
    T[ik, np.arange(ik.size)] = 1.0
    if ic.size:
        Kcc = K[np.ix_(ic, ic)]
        try:
            T[ic, :] = -np.linalg.solve(Kcc, K[np.ix_(ic, ik)])
        except np.linalg.LinAlgError:
            raise ValueError("massless degrees of freedom without stiffness: "
                             "a node with no mass must be connected elastically") from None
        if not np.all(np.isfinite(T)):
            raise ValueError("static condensation of massless DOFs failed (singular stiffness)")
    return T


@dataclass
class ReducedModel:
    """Matrices in generalized coordinates p, with physical q = T p.

    ``station_idx`` (n_st, 2): index in p of the x, y of each bearing station
    (these coordinates are physical, so bearing forces act directly on them).
    """

    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    G: np.ndarray
    Kb: np.ndarray
    Cb: np.ndarray
    f_gravity: np.ndarray
    T: np.ndarray  # (n_full, n_red)
    station_idx: np.ndarray

    @property
    def ndof(self) -> int:
        return self.M.shape[0]

    def project(self, T2, station_idx):
        """Apply a further basis q_this = T2 p2."""
        def pr(A):
            return T2.T @ A @ T2
        return ReducedModel(pr(self.M), pr(self.K), pr(self.C), pr(self.G), pr(self.Kb), pr(self.Cb),
                            T2.T @ self.f_gravity, self.T @ T2, station_idx)


def reduce_massless(mats: RotorMatrices) -> ReducedModel:
    """Exact static condensation of DOFs without inertia (Guyan)."""
    n = mats.ndof
    massless = _massless_dofs(mats.M)
    st = mats.station_dofs.ravel()
    if massless[st].any():
        bad = sorted({int(d) // 4 for d in st if massless[d]})
        raise ValueError(f"bearing station node(s) {bad} have no mass in x/y: add shaft mass or a [[point_mass]]")
    for name, A in (("damping", mats.C), ("gyroscopic", mats.G)):
        if massless.any() and np.abs(A[massless]).max() > 0.0:
            raise ValueError(f"massless DOFs carry {name} terms; give those nodes inertia (Id or shaft density)")
    keep = ~massless
    T = _guyan(mats.K, keep)
    full = ReducedModel(mats.M, mats.K, mats.C, mats.G, mats.Kb, mats.Cb, mats.f_gravity, np.eye(n),
                        mats.station_dofs.copy())
    # station indices in the kept coordinates
    pos = -np.ones(n, dtype=np.int64)
    pos[np.flatnonzero(keep)] = np.arange(keep.sum())
    return full.project(T, pos[mats.station_dofs])
