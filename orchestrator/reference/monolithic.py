"""Monolithic reference: the rotor and every bearing integrated as ONE ODE with scipy (no FMI).

``run_reference(definition, out_dir)`` takes the same :class:`SystemDefinition` as the
co-simulation master, builds the same physics cores in process (``fmu_rotor.rotor_core.RotorCore``
for the matrices, loads and run-up, ``fmu_bearing.bearing_core.FloatingRingBearingCore`` for the
films, ring and mount) and integrates, with ``z = (q, v, y_1, ..., y_nb)``::

    q' = v
    M v' = -(C + Omega(t) G) v - K q + f_g + P f_u(t) + sum_s B_s F_s(q_s, v_s, Omega, y_s)
    y_s' = f_s(y_s; q_s, v_s, Omega)                   (ring x, y, vx, vy, omega_R; mount)

``f_u`` is the unbalance force with the exact angular acceleration of the run-up profile,
``F_s`` the inner-film force on the journal of station s and ``f_s`` the ring/mount equations
of that bearing (``ring_dynamics.evaluate``, the same numba code the bearing FMU sub-steps).
Only the active bearing states are integrated (a fixed ring has none; a rigid mount none of
5-8).  A massless elastic mount is index-1: its rate ``w`` (entries 7-8) solves
``D w = -F_o(w) - K u`` by Newton at every evaluation.

Integration: ``scipy.integrate.Radau`` (default) or ``LSODA`` stepped one step at a time, its
dense output sampled at the output interval and streamed to ``OUT/results.h5`` through
``orchestrator.cosim.results.ResultWriter`` (bounded memory, same layout as the master's), with the same channel names as the
co-simulation records.  Tolerances: ``rtol`` relative, ``atol`` relative to the state scales
(positions: the smallest film clearance C_min; velocities: 1e4 C_min /s; ring spin: 1e3 rad/s),
i.e. ``atol_i = atol * scale_i``.  The Jacobian is semi-analytic: the rotor part exactly, the
bearing blocks by central differences of the bearing kernel (9 columns per bearing).
"""
from __future__ import annotations

import fnmatch
import math
import os
import platform
import sys
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numba as nb
import numpy as np
from numba.typed import List as _NbList

import fmu_bearing
import fmu_rotor
from fmu_bearing.ring import dynamics as rd
from fmu_bearing.bearing_core import GATHER as _GATHER
from fmu_bearing.bearing_core import OUTPUT_NAMES as BEARING_OUTPUTS
from fmu_bearing.bearing_core import FloatingRingBearingCore
from fmu_bearing.bearing_params import OUTPUTS as _BEARING_OUTPUT_SPECS
from fmu_bearing.film.global_forces import R_FX, R_FY, N_RES
from fmu_bearing.numba_source_stamp import register_source_tree
from fmu_rotor.fmu_interface import STATION_INPUTS as _ROTOR_STATION_INPUTS
from fmu_rotor.newmark import rotor_outputs
from orchestrator.cosim.results import ResultWriter

# This module's kernels have fmu_bearing's and fmu_rotor's kernels and layout constants compiled
# into them: their numba cache entries are stamped with all three sources (a change in any of
# them recompiles these kernels instead of loading stale ones).
register_source_tree(__file__, (os.path.dirname(fmu_bearing.__file__), os.path.dirname(fmu_rotor.__file__), __file__))

ROTOR_FMU = "FlexibleRotor"
BEARING_FMU = "FloatingRingBearing"
METHODS = ("Radau", "LSODA")
DEFAULT_RTOL = 1e-8
DEFAULT_ATOL = 1e-8

_BEARING_UNITS = {s.name: s.unit or "" for s in _BEARING_OUTPUT_SPECS}
_BEARING_TYPES = {s.name: s.type for s in _BEARING_OUTPUT_SPECS}
#: the rotor's per-station inputs, each driven by the bearing output journal.<suffix>
_STATION_FORCE_INPUTS = tuple(suffix for suffix, _unit, _desc in _ROTOR_STATION_INPUTS)


class ReferenceError(ValueError):
    """The system cannot be integrated by the reference (message names the reason)."""


# ====================================================================== numba kernels
@nb.njit(cache=True)
def _speed(pr, t):
    """(Omega, phi, alpha) of the run-up profile pr = (w0, w1, T, t_s, Phi(t0))."""
    w0, w1, T, ts = pr[0], pr[1], pr[2], pr[3]
    if t <= ts:
        om, ang, al = w0, w0 * t, 0.0
    elif t < ts + T:
        a = (w1 - w0) / T
        tau = t - ts
        om, ang, al = w0 + a * tau, w0 * t + 0.5 * a * tau * tau, a
    else:
        om, ang, al = w1, w0 * ts + 0.5 * (w0 + w1) * T + w1 * (t - ts - T), 0.0
    return om, ang - pr[4], al


@nb.njit(cache=True)
def _eval_bearing(model, params, ci, co, yb, jm, hm, work, res_i, res_o, dy, massless):
    """ring_dynamics.evaluate of one bearing (which solves a massless mount's algebraic rate
    yb[7:9] itself).  Returns the status."""
    p = params[0:rd.N_PARAM]
    gi = params[rd.OFF_GI:rd.OFF_GO]
    go = params[rd.OFF_GO:rd.OFF_SCALE]
    s0, s1, s2 = params[rd.OFF_SLICE], params[rd.OFF_SLICE + 1], params[rd.OFF_SLICE + 2]
    s3, s4, s5 = params[rd.OFF_SLICE + 3], params[rd.OFF_SLICE + 4], params[rd.OFF_SLICE + 5]
    # a massless mount's rate yb[7:9] is solved inside ring_dynamics.evaluate (Newton)
    return rd.evaluate(p, gi, go, model, ci, s0, s1, s2, co, s3, s4, s5, yb, jm, hm, work,
                       res_i, res_o, dy)


@nb.njit(cache=True)
def _bearing_at(b, z, n, om, st, soff, act_ptr, act_idx, ybase, yb, jm):
    """Fill the bearing's full state yb and journal motion jm from z."""
    ix = st[b, 0]
    iy = st[b, 1]
    jm[0] = z[ix]
    jm[1] = z[iy]
    jm[2] = z[n + ix]
    jm[3] = z[n + iy]
    jm[4] = om
    for k in range(rd.N_STATE):
        yb[k] = ybase[b, k]
    for a in range(act_ptr[b], act_ptr[b + 1]):
        yb[act_idx[a]] = z[soff[b] + a - act_ptr[b]]


@nb.njit(cache=True)
def _rhs_kernel(t, z, dz, n, AK, AC, AG, bfg, BP, me, beta, Bst, st, pr, models, plist, cilist,
                colist, soff, act_ptr, act_idx, ybase, massless, yfull, forces):
    """dz = f(t, z); also the full bearing states (yfull) and journal forces (forces).
    Returns 0 or the failing bearing's status * 100 + bearing index + 1."""
    om, phi, al = _speed(pr, t)
    acc = np.empty(n)
    for i in range(n):
        dz[i] = z[n + i]
        s = bfg[i]
        for j in range(n):
            s -= AK[i, j] * z[j] + (AC[i, j] + om * AG[i, j]) * z[n + j]
        acc[i] = s
    for u in range(me.shape[0]):
        a = phi + beta[u]
        fx = me[u] * (om * om * math.cos(a) + al * math.sin(a))
        fy = me[u] * (om * om * math.sin(a) - al * math.cos(a))
        for i in range(n):
            acc[i] += BP[i, 2 * u] * fx + BP[i, 2 * u + 1] * fy
    nbr = st.shape[0]
    jm = np.empty(5)
    hm = np.zeros(6)
    res_i = np.empty(N_RES)
    res_o = np.empty(N_RES)
    dy = np.empty(rd.N_STATE)
    for b in range(nbr):
        ci = cilist[b]
        work = np.empty((ci.shape[0], 3))
        yb = yfull[b]
        _bearing_at(b, z, n, om, st, soff, act_ptr, act_idx, ybase, yb, jm)
        status = _eval_bearing(models[b], plist[b], ci, colist[b], yb, jm, hm, work, res_i, res_o,
                               dy, massless[b])
        if status != 0:
            return status * 100 + b + 1
        fx = res_i[R_FX]
        fy = res_i[R_FY]
        forces[b, 0] = fx
        forces[b, 1] = fy
        for i in range(n):
            acc[i] += Bst[i, 2 * b] * fx + Bst[i, 2 * b + 1] * fy
        for a in range(act_ptr[b], act_ptr[b + 1]):
            dz[soff[b] + a - act_ptr[b]] = dy[act_idx[a]]
    for i in range(n):
        dz[n + i] = acc[i]
    for i in range(z.shape[0]):
        if not math.isfinite(dz[i]):
            return 1
    return 0


@nb.njit(cache=True)
def _jac_kernel(t, z, J, n, AK, AC, AG, Bst, st, pr, models, plist, cilist, colist, soff,
                act_ptr, act_idx, ybase, massless):
    """Jacobian df/dz: rotor blocks exact, bearing blocks by central differences of the
    bearing kernel w.r.t. its journal position/velocity and its own active states."""
    om, phi, al = _speed(pr, t)
    N = z.shape[0]
    for i in range(N):
        for j in range(N):
            J[i, j] = 0.0
    for i in range(n):
        J[i, n + i] = 1.0
        for j in range(n):
            J[n + i, j] = -AK[i, j]
            J[n + i, n + j] = -(AC[i, j] + om * AG[i, j])
    jm = np.empty(5)
    jp = np.empty(5)
    hm = np.zeros(6)
    res_i = np.empty(N_RES)
    res_o = np.empty(N_RES)
    dyp = np.empty(rd.N_STATE)
    dym = np.empty(rd.N_STATE)
    yb = np.empty(rd.N_STATE)
    ybp = np.empty(rd.N_STATE)
    for b in range(st.shape[0]):
        ci = cilist[b]
        work = np.empty((ci.shape[0], 3))
        params = plist[b]
        _bearing_at(b, z, n, om, st, soff, act_ptr, act_idx, ybase, yb, jm)
        c = params[rd.OFF_GI + 2]
        na = act_ptr[b + 1] - act_ptr[b]
        for col in range(4 + na):
            if col < 4:
                k = col
                zc = (st[b, 0] if k % 2 == 0 else st[b, 1]) + (n if k >= 2 else 0)
                d = 1e-6 * c * (1.0 if k < 2 else 1e4) + 1e-7 * abs(jm[k])
            else:
                a = act_ptr[b] + col - 4
                k = act_idx[a]
                zc = soff[b] + col - 4
                d = 1e-6 * params[rd.OFF_SCALE + k] + 1e-7 * abs(yb[k])
            fpx = 0.0
            fpy = 0.0
            gx = 0.0
            gy = 0.0
            for sgn in range(2):
                s = 1.0 if sgn == 0 else -1.0
                for m in range(5):
                    jp[m] = jm[m]
                for m in range(rd.N_STATE):
                    ybp[m] = yb[m]
                if col < 4:
                    jp[k] += s * d
                else:
                    ybp[k] += s * d
                status = _eval_bearing(models[b], params, ci, colist[b], ybp, jp, hm, work,
                                       res_i, res_o, dyp if sgn == 0 else dym, massless[b])
                if status != 0:
                    return status * 100 + b + 1
                if sgn == 0:
                    fpx = res_i[R_FX]
                    fpy = res_i[R_FY]
                else:
                    gx = (fpx - res_i[R_FX]) / (2.0 * d)
                    gy = (fpy - res_i[R_FY]) / (2.0 * d)
            for i in range(n):
                J[n + i, zc] += Bst[i, 2 * b] * gx + Bst[i, 2 * b + 1] * gy
            for a2 in range(act_ptr[b], act_ptr[b + 1]):
                r = soff[b] + a2 - act_ptr[b]
                kk = act_idx[a2]
                J[r, zc] += (dyp[kk] - dym[kk]) / (2.0 * d)
    return 0


@nb.njit(cache=True)
def _sample_kernel(t, z, row, n, st_all, b_station, Tprobe, pr, st, models, plist, cilist, colist,
                   soff, act_ptr, act_idx, ybase, massless, gather, fsel):
    """Every variable of MonolithicModel.variables() at (t, z) into ``row`` (same order): the
    bearing outputs through ring_dynamics.step_kernel without advancing, exactly as the bearing
    core's evaluate_outputs.  Returns 0 or status * 100 + bearing index + 1."""
    om, phi, _al = _speed(pr, t)
    nst = st_all.shape[0]
    k = rotor_outputs(z[:n], z[n:2 * n], st_all.reshape(-1), om, phi, Tprobe, row)
    k_in = k
    nin = fsel.shape[0]
    k += nin * nst
    for i in range(k_in, k):
        row[i] = 0.0
    inputs = np.zeros(rd.N_INPUTS)
    scratch = np.zeros(rd.SCRATCH_SIZE)
    iscratch = np.zeros(16, dtype=np.int64)
    results = np.zeros(rd.N_RESULTS)
    out = np.zeros(gather.shape[0])
    jm = np.empty(5)
    hm = np.zeros(6)
    res_i = np.empty(N_RES)
    res_o = np.empty(N_RES)
    dy = np.empty(rd.N_STATE)
    yb = np.empty(rd.N_STATE)
    active = np.zeros(1, dtype=np.int64)
    jac = np.zeros((1, 1))
    ws = np.zeros(4)
    for b in range(st.shape[0]):
        ci = cilist[b]
        work = np.empty((ci.shape[0], 3))
        _bearing_at(b, z, n, om, st, soff, act_ptr, act_idx, ybase, yb, jm)
        status = _eval_bearing(models[b], plist[b], ci, colist[b], yb, jm, hm, work, res_i, res_o,
                               dy, massless[b])
        if status != 0:
            return status * 100 + b + 1
        for m in range(5):
            inputs[m] = jm[m]
            inputs[5 + m] = jm[m]
        status = rd.step_kernel(models[b], plist[b], ci, colist[b], inputs, 0.0, yb, active, jac,
                                ws, scratch, iscratch, results, False, gather, out)
        if status != 0:
            return status * 100 + b + 1
        for m in range(out.shape[0]):
            row[k + m] = out[m]
        for m in range(nin):
            row[k_in + nin * b_station[b] + m] = out[fsel[m]]
        k += out.shape[0]
        for m in range(5):
            row[k + m] = jm[m]
        for m in range(4):
            row[k + 5 + m] = 0.0
        k += 9
    return 0


# ====================================================================== model assembly
@dataclass
class ReferenceSummary:
    """What :func:`run_reference` did (times in s)."""

    status: str
    message: str
    out_dir: Path
    results_path: Path
    method: str
    rtol: float
    atol: float
    start_time: float
    stop_time: float
    end_time: float
    n_samples: int
    n_states: int
    wall_time: float
    n_steps: int = 0
    n_rhs: int = 0
    n_jac: int = 0
    n_lu: int = 0
    channels: list = field(default_factory=list)

    def __str__(self) -> str:
        return (f"reference ({self.method}, rtol={self.rtol:g}, atol={self.atol:g}): {self.status}"
                f"{' - ' + self.message if self.message else ''}; t = {self.start_time:g} .. "
                f"{self.end_time:g} s, {self.n_samples} samples, {self.n_states} states, "
                f"{self.n_steps} steps, {self.n_rhs} f-evaluations, {self.n_jac} Jacobians, "
                f"{self.n_lu} LU; wall {self.wall_time:.2f} s -> {self.results_path}")


def _resolve_rotor_file(definition, value):
    from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE

    if not value:
        return Path(DEFAULT_ROTOR_FILE)
    s = str(value)
    if s.startswith("file://"):
        s = s[7:]
    p = Path(s)
    if not p.is_absolute():
        base = getattr(definition, "path", None)
        if base:
            cand = Path(base).resolve().parent / p
            if cand.exists():
                return cand
    return p


class MonolithicModel:
    """The system as one first-order ODE (see the module docstring).

    Attributes: ``rotor`` (RotorCore), ``bearings`` {component: FloatingRingBearingCore},
    ``stations`` {component: station}, ``z0`` initial state, ``n`` rotor DOF, ``scale`` the
    state scales used for ``atol``."""

    def __init__(self, definition):
        from fmu_rotor.rotor_core import RotorCore
        from fmu_rotor.rotor_file import load_rotor_file
        from fmu_rotor.speed import RunUpProfile

        comps = definition.components
        rotors = [c for c in comps.values() if c.fmu == ROTOR_FMU]
        others = [c for c in comps.values() if c.fmu not in (ROTOR_FMU, BEARING_FMU)]
        if len(rotors) != 1:
            raise ReferenceError(f"the reference needs exactly one {ROTOR_FMU} component, "
                                 f"found {len(rotors)}")
        if others:
            raise ReferenceError(f"the reference integrates only {ROTOR_FMU} and {BEARING_FMU} "
                                 f"components; unsupported: {', '.join(c.name for c in others)} "
                                 f"({', '.join(str(c.fmu) for c in others)})")
        rs = rotors[0]
        self.rotor_name = rs.name
        rp = dict(rs.parameters)
        if str(rp.get("speed_source", "profile")) != "profile":
            raise ReferenceError(f"{rs.name}.speed_source: the reference needs 'profile' "
                                 f"(an external speed input has no source in the monolithic model)")
        path = _resolve_rotor_file(definition, rp.get("rotor_file", ""))
        rdef = load_rotor_file(path)
        sp = rdef.speed
        profile = RunUpProfile(float(rp.get("speed.start_speed", sp.start_speed)),
                               float(rp.get("speed.end_speed", sp.end_speed)),
                               float(rp.get("speed.ramp_time", sp.ramp_time)),
                               float(rp.get("speed.start_time", sp.start_time)))
        n_modes = int(rp.get("n_modes", 0) or 0)
        self.rotor = RotorCore(rdef, n_modes=None if n_modes == 0 else n_modes,
                               unbalance_scale=float(rp.get("unbalance_scale", 1.0)), profile=profile)
        self.rotor_file = path
        t0 = float(definition.simulation.start_time)
        self.rotor.reset(t0)
        ls = self.rotor.linear_system()
        self.ls = ls
        self.profile = profile
        n = ls.M.shape[0]
        self.n = n
        Minv = np.linalg.inv(ls.M)
        self.AK = np.ascontiguousarray(Minv @ ls.K)
        self.AC = np.ascontiguousarray(Minv @ ls.C)
        self.AG = np.ascontiguousarray(Minv @ ls.G)
        self.bfg = np.ascontiguousarray(Minv @ ls.f_gravity)
        self.BP = np.ascontiguousarray(Minv @ ls.P_unbalance).reshape(n, -1)
        self.me = np.ascontiguousarray(ls.me, dtype=float)
        self.beta = np.ascontiguousarray(ls.beta, dtype=float)
        self.pr = np.array([profile.start_speed, profile.end_speed, profile.ramp_time,
                            profile.start_time, profile.angle(t0)])
        # bearings, in the order of the rotor's stations
        st_names = list(self.rotor.station_names)
        by_station = {}
        for c in comps.values():
            if c.fmu != BEARING_FMU:
                continue
            if not c.station:
                raise ReferenceError(f"bearing {c.name} has no station: the reference wires each "
                                     f"bearing to a rotor station")
            if c.station not in st_names:
                raise ReferenceError(f"bearing {c.name}: station {c.station!r} is not a station of "
                                     f"the rotor ({', '.join(st_names)})")
            if c.station in by_station:
                raise ReferenceError(f"station {c.station} has two bearings: "
                                     f"{by_station[c.station].name} and {c.name}")
            by_station[c.station] = c
        self._check_connections(definition, by_station)
        self.bearing_specs = []
        self.bearings = {}
        self.stations = {}
        st_rows = []
        b_station = []
        Bcols = []
        models, plist, cil, col = [], _NbList(), _NbList(), _NbList()
        act_ptr = [0]
        act_idx = []
        ybase = []
        massless = []
        soff = []
        off = 2 * n
        cmin = math.inf
        for s_i, stn in enumerate(st_names):
            c = by_station.get(stn)
            if c is None:
                continue  # station without bearing: free journal (no force)
            params = {k: v for k, v in c.parameters.items()}
            core = FloatingRingBearingCore(params)
            self.bearing_specs.append(c)
            self.bearings[c.name] = core
            self.stations[c.name] = stn
            st_rows.append(ls.station_idx[s_i])
            b_station.append(s_i)
            Bcols.append(Minv[:, ls.station_idx[s_i]])
            models.append(core.model)
            plist.append(np.ascontiguousarray(core.params, dtype=float))
            cil.append(np.ascontiguousarray(core._coef_i, dtype=float))
            col.append(np.ascontiguousarray(core._coef_o, dtype=float))
            p = core.p
            act = [] if p["ring.fixed"] else [0, 1, 2, 3, 4]
            ml = False
            if p["mount.elastic"]:
                ml = p["mount.m"] + (p["ring.m"] if p["ring.fixed"] else 0.0) <= 0.0
                act += [5, 6] if ml else [5, 6, 7, 8]
            soff.append(off)
            off += len(act)
            act_idx += act
            act_ptr.append(len(act_idx))
            ybase.append(core.initial_state())
            massless.append(ml)
            cmin = min(cmin, p["inner.C"], p["outer.C"] if not p["ring.fixed"] else math.inf)
        if not self.bearings:
            cmin = 1e-5
        self.N = off
        nb_ = len(self.bearings)
        self.st = np.array(st_rows, dtype=np.int64).reshape(nb_, 2)
        self.b_station = np.array(b_station, dtype=np.int64)
        self.st_all = np.ascontiguousarray(ls.station_idx, dtype=np.int64)
        self.T_probe = np.ascontiguousarray(ls.T_probe, dtype=float)
        self._fsel = np.array([BEARING_OUTPUTS.index(f"journal.{x}") for x in _STATION_FORCE_INPUTS],
                              dtype=np.int64)
        self.Bst = np.ascontiguousarray(np.hstack(Bcols) if Bcols else np.zeros((n, 0)))
        self.models = np.array(models, dtype=np.int64)
        if nb_ == 0:  # typed lists need one element for their type
            dummy = np.zeros((1, 1, 1, 4, 4))
            plist.append(np.zeros(rd.N_PACKED))
            cil.append(dummy)
            col.append(dummy)
        self.plist, self.cil, self.col = plist, cil, col
        self.soff = np.array(soff, dtype=np.int64)
        self.act_ptr = np.array(act_ptr, dtype=np.int64)
        self.act_idx = np.array(act_idx, dtype=np.int64)
        self.ybase = np.array(ybase, dtype=float).reshape(nb_, rd.N_STATE)
        self.massless = np.array(massless, dtype=np.bool_)
        # initial state and scales
        z0 = np.zeros(self.N)
        z0[:n] = ls.q0
        z0[n:2 * n] = ls.v0
        scale = np.empty(self.N)
        scale[:n] = cmin
        scale[n:2 * n] = 1e4 * cmin
        bscale = np.array([cmin, cmin, 1e4 * cmin, 1e4 * cmin, 1e3, cmin, cmin, 1e4 * cmin,
                           1e4 * cmin])
        for b in range(nb_):
            for a in range(act_ptr[b], act_ptr[b + 1]):
                z0[soff[b] + a - act_ptr[b]] = self.ybase[b, act_idx[a]]
                scale[soff[b] + a - act_ptr[b]] = bscale[act_idx[a]]
        self.z0 = z0
        self.scale = scale
        self.cmin = cmin
        self.t0 = t0
        self._yfull = np.zeros((max(nb_, 1), rd.N_STATE))
        self._forces = np.zeros((max(nb_, 1), 2))
        self.n_rhs = 0
        self.n_jac = 0

    def _check_connections(self, definition, by_station):
        """The reference wires each station to its bearing itself (journal motion and speed to
        the bearing, film force and linearization back); any other connection (a housing on a
        structure, an oil temperature, an explicit link) changes the physics in ways it does not
        model, so it is refused."""
        r = self.rotor_name
        allowed = set()
        for stn, spec in by_station.items():
            if getattr(spec, "housing", None):
                raise ReferenceError(f"bearing {spec.name}: housing = {spec.housing!r}; the reference "
                                     f"supports fixed housings only")
            b = spec.name
            for suf in ("x", "y", "vx", "vy"):
                allowed.add((r, f"{stn}.{suf}", b, f"journal.{suf}"))
            allowed.add((r, "omega", b, "journal.omega"))
            for suf in _STATION_FORCE_INPUTS:
                allowed.add((b, f"journal.{suf}", r, f"{stn}.{suf}"))
        for con in getattr(definition, "connections", None) or []:
            src, dst = _connection_end(con, "src"), _connection_end(con, "dst")
            if src is None or dst is None or (src + dst) not in allowed:
                raise ReferenceError(
                    f"connection {'.'.join(src or ('?',))} -> {'.'.join(dst or ('?',))}: the "
                    f"reference models only the rotor-bearing station wiring (fixed housings, "
                    f"constant oil temperature)")

    # ------------------------------------------------------------------ ODE
    def fun(self, t, z):
        dz = np.empty_like(z)
        st = _rhs_kernel(t, z, dz, self.n, self.AK, self.AC, self.AG, self.bfg, self.BP, self.me,
                         self.beta, self.Bst, self.st, self.pr, self.models, self.plist, self.cil,
                         self.col, self.soff, self.act_ptr, self.act_idx, self.ybase,
                         self.massless, self._yfull, self._forces)
        self.n_rhs += 1
        if st != 0:
            self._raise(st, t)
        return dz

    def jac(self, t, z):
        J = np.empty((self.N, self.N))
        st = _jac_kernel(t, z, J, self.n, self.AK, self.AC, self.AG, self.Bst, self.st, self.pr,
                         self.models, self.plist, self.cil, self.col, self.soff, self.act_ptr,
                         self.act_idx, self.ybase, self.massless)
        self.n_jac += 1
        if st != 0:
            self._raise(st, t)
        return J

    def _raise(self, code, t):
        if code == 1:
            raise FloatingPointError(f"non-finite derivative at t = {t} s")
        b = code % 100 - 1
        name = self.bearing_specs[b].name if 0 <= b < len(self.bearing_specs) else "?"
        raise FloatingPointError(f"bearing {name} failed at t = {t} s: "
                                 f"{rd.STATUS_TEXT.get(code // 100, code // 100)}")

    # ------------------------------------------------------------------ outputs
    def speed(self, t):
        return _speed(self.pr, float(t))

    def full_bearing_states(self, t, z):
        """(n_bearings, 9) full ring/mount states at (t, z) (massless-mount rates solved)."""
        self.fun(t, z)
        self.n_rhs -= 1
        return self._yfull[:len(self.bearings)].copy()

    def variables(self):
        """Every recordable variable: ``[(component.variable, unit, type, is_output)]``:
        rotor outputs, bearing outputs, and the station/journal inputs (equal to the outputs
        wired to them)."""
        from fmu_rotor.fmu_interface import STATION_INPUTS, STATION_OUTPUTS

        r = self.rotor_name
        out = []
        for stn in self.rotor.station_names:
            for suffix, unit, _d, _desc in STATION_OUTPUTS:
                out.append((f"{r}.{stn}.{suffix}", unit, "Real", True))
        out += [(f"{r}.omega", "rad/s", "Real", True), (f"{r}.phi", "rad", "Real", True)]
        for p in self.rotor.probe_names:
            out += [(f"{r}.{p}.x", "m", "Real", True), (f"{r}.{p}.y", "m", "Real", True)]
        for stn in self.rotor.station_names:
            for suffix, unit, _desc in STATION_INPUTS:
                out.append((f"{r}.{stn}.{suffix}", unit, "Real", False))
        for spec in self.bearing_specs:
            for name in BEARING_OUTPUTS:
                out.append((f"{spec.name}.{name}", _BEARING_UNITS[name], _BEARING_TYPES[name], True))
            for name, unit in (("journal.x", "m"), ("journal.y", "m"), ("journal.vx", "m/s"),
                               ("journal.vy", "m/s"), ("journal.omega", "rad/s"), ("housing.x", "m"),
                               ("housing.y", "m"), ("housing.vx", "m/s"), ("housing.vy", "m/s")):
                out.append((f"{spec.name}.{name}", unit, "Real", False))
        return out

    def sample_row(self, t, z, row=None):
        """All :meth:`variables` at (t, z) as one array in their order (one numba call)."""
        if row is None:
            row = np.empty(self.n_variables)
        st = _sample_kernel(float(t), np.ascontiguousarray(z, dtype=float), row, self.n, self.st_all,
                            self.b_station, self.T_probe, self.pr, self.st, self.models, self.plist,
                            self.cil, self.col, self.soff, self.act_ptr, self.act_idx, self.ybase,
                            self.massless, _GATHER, self._fsel)
        if st != 0:
            self._raise(st, t)
        return row

    @property
    def n_variables(self) -> int:
        return (4 + len(_STATION_FORCE_INPUTS)) * len(self.rotor.station_names) + 2 + 2 * len(self.rotor.probe_names) \
            + (len(BEARING_OUTPUTS) + 9) * len(self.bearing_specs)

    def sample(self, t, z):
        """All :meth:`variables` at (t, z) as a dict name -> value, through the bearing cores'
        public ``evaluate_outputs`` (slow; :meth:`sample_row` is the fast path)."""
        r = self.rotor_name
        n = self.n
        om, phi, _al = self.speed(t)
        v = {}
        ls = self.ls
        for s_i, stn in enumerate(self.rotor.station_names):
            ix, iy = ls.station_idx[s_i]
            v[f"{r}.{stn}.x"] = z[ix]
            v[f"{r}.{stn}.y"] = z[iy]
            v[f"{r}.{stn}.vx"] = z[n + ix]
            v[f"{r}.{stn}.vy"] = z[n + iy]
            for suffix in _STATION_FORCE_INPUTS:
                v[f"{r}.{stn}.{suffix}"] = 0.0
        v[f"{r}.omega"] = om
        v[f"{r}.phi"] = phi
        pd = (ls.T_probe @ z[:n]).reshape(-1, 2)
        for k, p in enumerate(self.rotor.probe_names):
            v[f"{r}.{p}.x"] = pd[k, 0]
            v[f"{r}.{p}.y"] = pd[k, 1]
        if self.bearings:
            yfull = self.full_bearing_states(t, z)
        zero4 = np.zeros(4)
        for b, spec in enumerate(self.bearing_specs):
            stn = self.stations[spec.name]
            journal = np.array([v[f"{r}.{stn}.x"], v[f"{r}.{stn}.y"], v[f"{r}.{stn}.vx"],
                                v[f"{r}.{stn}.vy"], om])
            outs = self.bearings[spec.name].evaluate_outputs(yfull[b], journal, zero4)
            for name, val in zip(BEARING_OUTPUTS, outs):
                v[f"{spec.name}.{name}"] = float(val)
            for suffix in _STATION_FORCE_INPUTS:
                v[f"{r}.{stn}.{suffix}"] = v[f"{spec.name}.journal.{suffix}"]
            for k, name in enumerate(("x", "y", "vx", "vy", "omega")):
                v[f"{spec.name}.journal.{name}"] = journal[k]
            for name in ("x", "y", "vx", "vy"):
                v[f"{spec.name}.housing.{name}"] = 0.0
        return v


def _connection_end(con, which):
    """(component, variable) of the ``which`` ("src"/"dst") end of a connection: objects with
    ``<which>_component``/``<which>_variable`` or ``<which>`` = "comp.var" or (comp, var)."""
    for a, b in ((f"{which}_component", f"{which}_variable"), (f"{which}_comp", f"{which}_var")):
        if hasattr(con, a) and hasattr(con, b):
            return str(getattr(con, a)), str(getattr(con, b))
    val = getattr(con, which, None)
    if val is None and isinstance(con, (tuple, list)) and len(con) == 2:
        val = con[0] if which == "src" else con[1]
    if isinstance(val, str) and "." in val:
        comp, var = val.split(".", 1)
        return comp, var
    if isinstance(val, (tuple, list)) and len(val) == 2:
        return str(val[0]), str(val[1])
    return None


def resolve_channels(patterns, variables):
    """Expand the system's channel patterns ("comp.var"; fnmatch globs match outputs only,
    an exact name may also be an input) in pattern order, without duplicates, into
    ``[(name, unit, type)]``.  A pattern that matches nothing is an error."""
    if not patterns:
        raise ReferenceError("the system records no channels")
    info = {v[0]: v for v in variables}
    outputs = [v[0] for v in variables if v[3]]
    out = []
    seen = set()
    for pat in patterns:
        if pat in info:
            hits = [pat]
        else:
            hits = [n for n in outputs if fnmatch.fnmatchcase(n, pat)]
        if not hits:
            raise ReferenceError(f"channel {pat!r} matches no variable of the reference model")
        for h in hits:
            if h not in seen:
                seen.add(h)
                out.append(h)
    return [(n, info[n][1], info[n][2]) for n in out]


# ====================================================================== driver
def _metadata(definition, model, method, rtol, atol, stop, interval, macro_step):
    import importlib.metadata as im

    versions = {}
    for pkg in ("numpy", "scipy", "numba", "h5py", "fmpy", "frb-cosim"):
        try:
            versions[pkg] = im.version(pkg)
        except im.PackageNotFoundError:
            pass
    comps = {c.name: {"fmu": c.fmu, "station": c.station, "rotor": getattr(c, "rotor", None),
                      "housing": getattr(c, "housing", None), "parameters": dict(c.parameters)}
             for c in definition.components.values()}
    for name, core in model.bearings.items():  # every parameter, defaults included
        comps[name]["parameters"] = {k: v for k, v in core.p.items()}
    sim = definition.simulation
    return {
        "kind": "monolithic reference",
        "title": getattr(definition, "title", ""),
        "system_path": str(definition.path) if getattr(definition, "path", None) else None,
        "simulation": {"start_time": sim.start_time, "stop_time": stop, "macro_step": sim.macro_step,
                       "output_interval": sim.output_interval},
        "components": comps,
        "bearings": {spec.name: {"rotor": model.rotor_name, "station": model.stations[spec.name]}
                     for spec in model.bearing_specs},
        "solver": f"scipy.integrate.{method}", "rtol": rtol, "atol": atol,
        "atol_scales": {"position_m": model.cmin, "velocity_m_s": 1e4 * model.cmin,
                        "ring_speed_rad_s": 1e3},
        "start_time": model.t0, "stop_time": stop, "output_interval": interval,
        "macro_step_ignored": macro_step, "n_states": model.N, "rotor_dof": model.n,
        "rotor_file": str(model.rotor_file), "versions": versions,
        "python": platform.python_version(),
    }


def run_reference(definition, out_dir, *, stop_time=None, macro_step=None, rtol=DEFAULT_RTOL,
                  atol=DEFAULT_ATOL, method="Radau", progress=False, max_step=None,
                  first_step=None):
    """Integrate ``definition`` monolithically and write ``OUT/results.h5``.

    ``stop_time`` overrides the system's; ``macro_step`` is accepted for symmetry with the
    master and only recorded (the ODE solver chooses its own steps); ``rtol``/``atol`` see the
    module docstring; ``method`` "Radau" or "LSODA".  Samples at ``start_time + k *
    output_interval`` up to ``stop_time`` (inclusive).  Returns a :class:`ReferenceSummary`;
    a solver failure or Ctrl-C keeps the samples written so far (status "failed" /
    "interrupted")."""
    from scipy.integrate import LSODA, Radau

    if method not in METHODS:
        raise ReferenceError(f"method must be one of {METHODS}, got {method!r}")
    if not (rtol > 0 and atol > 0):
        raise ReferenceError("rtol and atol must be > 0")
    sim = definition.simulation
    t0 = float(sim.start_time)
    stop = float(sim.stop_time if stop_time is None else stop_time)
    interval = float(sim.output_interval)
    if not stop > t0:
        raise ReferenceError(f"stop_time {stop} s must be after start_time {t0} s")
    if not interval > 0:
        raise ReferenceError(f"output_interval must be > 0, got {interval}")
    model = MonolithicModel(definition)
    all_vars = model.variables()
    var_index = {v[0]: i for i, v in enumerate(all_vars)}
    channels = resolve_channels(list(definition.channels or []), all_vars)
    names = [c[0] for c in channels]
    meta = _metadata(definition, model, method, rtol, atol, stop, interval, macro_step)
    writer = ResultWriter(out_dir, channels, meta, system_text=getattr(definition, "source_text", "") or "")
    n_out = int(math.floor((stop - t0) / interval * (1 + 1e-12) + 1e-9))
    out_times = t0 + interval * np.arange(n_out + 1)
    out_times[-1] = min(out_times[-1], stop)
    if out_times[-1] < stop * (1 - 1e-12) - 1e-15:
        out_times = np.append(out_times, stop)
    atol_v = atol * model.scale
    kw = {}
    if max_step is not None:
        kw["max_step"] = max_step
    if first_step is not None:
        kw["first_step"] = first_step
    wall0 = _time.perf_counter()
    status, message = "completed", ""
    k_out = 0
    n_steps = 0
    solver = None
    t_end = t0
    bar = None
    if progress:
        try:
            from tqdm import tqdm
            bar = tqdm(total=round(stop - t0, 12), desc="reference, simulated time",
                       bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.4g}/{total:.4g} s "
                                  "[{elapsed}<{remaining}]", file=sys.stderr, dynamic_ncols=True)
        except ImportError:
            bar = None
    try:
        if method == "Radau":
            solver = Radau(model.fun, t0, model.z0.copy(), stop, rtol=rtol, atol=atol_v,
                           jac=model.jac, **kw)
        else:
            solver = LSODA(model.fun, t0, model.z0.copy(), stop, rtol=rtol, atol=atol_v,
                           jac=model.jac, **kw)

        pick = np.array([var_index[nm] for nm in names], dtype=np.int64)
        row = np.empty(model.n_variables)

        def emit(t, z):
            writer.append(t, model.sample_row(t, z, row)[pick])

        emit(t0, model.z0)
        k_out = 1
        while k_out < len(out_times):
            msg = solver.step()
            n_steps += 1
            if solver.status == "failed":
                status, message = "failed", f"solver failed at t = {solver.t} s: {msg}"
                break
            t_new = solver.t
            if k_out < len(out_times) and out_times[k_out] <= t_new:
                dense = solver.dense_output()
                while k_out < len(out_times) and out_times[k_out] <= t_new:
                    tk = out_times[k_out]
                    emit(tk, solver.y if tk == t_new else dense(tk))
                    k_out += 1
            if bar is not None:
                bar.update(t_new - t_end)
            t_end = t_new
            if solver.status == "finished" and k_out < len(out_times):
                emit(out_times[k_out], solver.y)
                k_out += 1
    except KeyboardInterrupt:
        status, message = "interrupted", f"interrupted at t = {t_end} s"
    except FloatingPointError as exc:
        status, message = "failed", str(exc)
    finally:
        if bar is not None:
            bar.close()
        writer.close(status=status, message=message)
    wall = _time.perf_counter() - wall0
    res_path = Path(out_dir) / "results.h5"
    summary = ReferenceSummary(
        status=status, message=message, out_dir=Path(out_dir), results_path=res_path,
        method=method, rtol=rtol, atol=atol, start_time=t0, stop_time=stop,
        end_time=float(out_times[k_out - 1]) if k_out else t0, n_samples=k_out, n_states=model.N,
        wall_time=wall, n_steps=n_steps, n_rhs=model.n_rhs,
        n_jac=model.n_jac, n_lu=int(getattr(solver, "nlu", 0) or 0), channels=names)
    return summary


def orbit_rms_error(ref, other, stations, rotor="rotor", t_min=0.0):
    """Relative RMS journal-orbit error ``e = sqrt(sum_s mean_t |r_s - r_s,ref|^2) /
    sqrt(sum_s mean_t |r_s,ref|^2)`` with ``r_s = (x_s, y_s)`` the journal centre of station s,
    over the common output times t >= t_min (structured arrays from load_results)."""
    t_ref, t_o = ref["time"], other["time"]
    common, i_r, i_o = np.intersect1d(np.round(t_ref, 12), np.round(t_o, 12), return_indices=True)
    sel = common >= t_min - 1e-12
    i_r, i_o = i_r[sel], i_o[sel]
    if i_r.size < 10:
        raise ValueError(f"only {i_r.size} common output times to compare")
    num = den = 0.0
    for s in stations:
        for c in ("x", "y"):
            a = ref[f"{rotor}.{s}.{c}"][i_r]
            b = other[f"{rotor}.{s}.{c}"][i_o]
            num += float(np.mean((b - a) ** 2))
            den += float(np.mean(a ** 2))
    return math.sqrt(num / den)


def orbit_envelope_error(ref, other, stations, rotor="rotor", window=0.25):
    """Relative RMS difference of the journal-orbit envelopes, for long run-ups through
    self-excited whirl where the orbits' phases decorrelate: per window of ``window`` s,
    ``A_w = sqrt(sum_s mean_{t in w} |r_s|^2)``; returns ``sqrt(mean_w (A_w - A_w,ref)^2) /
    sqrt(mean_w A_w,ref^2)`` over the common output times."""
    t_ref, t_o = ref["time"], other["time"]
    common, i_r, i_o = np.intersect1d(np.round(t_ref, 12), np.round(t_o, 12), return_indices=True)
    if i_r.size < 10:
        raise ValueError(f"only {i_r.size} common output times to compare")
    edges = np.arange(common[0], common[-1] + window, window)
    w = np.searchsorted(edges, common, side="right") - 1
    a_ref = np.zeros(edges.size)
    a_oth = np.zeros(edges.size)
    cnt = np.bincount(w, minlength=edges.size).astype(float)
    for s in stations:
        for c in ("x", "y"):
            a_ref += np.bincount(w, ref[f"{rotor}.{s}.{c}"][i_r] ** 2, minlength=edges.size)
            a_oth += np.bincount(w, other[f"{rotor}.{s}.{c}"][i_o] ** 2, minlength=edges.size)
    ok = cnt > 0
    a_ref = np.sqrt(a_ref[ok] / cnt[ok])
    a_oth = np.sqrt(a_oth[ok] / cnt[ok])
    return math.sqrt(float(np.mean((a_oth - a_ref) ** 2)) / float(np.mean(a_ref ** 2)))


__all__ = ["run_reference", "orbit_rms_error", "orbit_envelope_error", "MonolithicModel", "ReferenceSummary", "ReferenceError",
           "resolve_channels", "METHODS"]
