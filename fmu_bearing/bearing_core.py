"""The floating ring bearing as a plain Python object over the numba kernels (no FMI).

    core = FloatingRingBearingCore({"ring.m": 2.2e-3})     # parameters by FMU name
    core.reset(0.0, journal=[x, y, vx, vy, omega], housing=[x, y, vx, vy])
    core.step(t, h, journal, housing)                      # advance t -> t + h
    core.output("journal.Fx"), core.outputs()              # OUTPUTS order

The FMU slave is a thin adapter over this class; the tests and the monolithic reference use
it directly.  See ring_dynamics for the equations and docs/bearing_model.md.
"""
from __future__ import annotations

import math

import numpy as np

from .bearing_params import (OUTPUTS, PARAMETERS, drift_residual_active, effective_linearization,
                             film_viscosities, validate_parameters)
from .film.global_forces import (G_B, G_C, G_D, G_DC, G_EPS_C, G_ETA, G_KC, G_MU, MODEL_FINITE,
                          MODEL_SHORT, N_RES, R_CONTACT, R_EPS, R_FX, R_FY, R_HMIN,
                          R_OMEGA_EFF, R_PMAX, R_TJ)
from .ring import dynamics as rd
from .film.table import FIELDS, default_table

OUTPUT_NAMES = tuple(s.name for s in OUTPUTS)
_OUT_INDEX = {n: i for i, n in enumerate(OUTPUT_NAMES)}
_I, _O, _L, _E, _X = 0, N_RES, rd.OFF_LIN, rd.OFF_EXTRA, rd.OFF_DERIVED
#: where each output comes from in the kernel's result vector (ring_dynamics.step_kernel)
_SOURCE = {
    "journal.Fx": _I + R_FX, "journal.Fy": _I + R_FY, "journal.torque": _I + R_TJ,
    "housing.Fx": _E + 0, "housing.Fy": _E + 1, "ring.omega": _X + 0,
    "ring.speed_ratio": _X + 1, "ring.x": _E + 4, "ring.y": _E + 5, "mount.x": _E + 2,
    "mount.y": _E + 3, "inner.eps": _I + R_EPS, "outer.eps": _O + R_EPS,
    "inner.omega_eff": _I + R_OMEGA_EFF, "outer.omega_eff": _O + R_OMEGA_EFF,
    "inner.h_min": _I + R_HMIN, "outer.h_min": _O + R_HMIN, "inner.p_max": _I + R_PMAX,
    "outer.p_max": _O + R_PMAX, "power_loss": _X + 2,
    "journal.dFx_dx": _L + 0, "journal.dFx_dy": _L + 1, "journal.dFy_dx": _L + 2,
    "journal.dFy_dy": _L + 3, "journal.dFx_dvx": _L + 4, "journal.dFx_dvy": _L + 5,
    "journal.dFy_dvx": _L + 6, "journal.dFy_dvy": _L + 7,
    "journal.Fx_drift": rd.OFF_DRIFT, "journal.Fy_drift": rd.OFF_DRIFT + 1,
    "inner.contact": _I + R_CONTACT, "outer.contact": _O + R_CONTACT,
}
GATHER = np.array([_SOURCE[n] for n in OUTPUT_NAMES], dtype=np.int64)


class BearingError(ValueError):
    """Invalid input or a failed step of the bearing core (message says what is wrong)."""


def _finite_vector(name, values, n):
    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.shape != (n,):
        raise BearingError(f"{name} needs {n} values, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        bad = [i for i in range(n) if not math.isfinite(arr[i])]
        raise BearingError(f"{name} has non-finite entries at positions {bad}: {arr.tolist()}")
    return arr


class FloatingRingBearingCore:
    """Full-floating ring bearing: two films, ring translation and spin, optional mount."""

    def __init__(self, parameters: dict | None = None, table=None):
        self._table = table
        film_model = (parameters or {}).get("film_model", "finite")
        rng = None
        if film_model == "finite":
            self._table = table or default_table()
            rng = self._table.b_over_d_range
        try:
            self.p = validate_parameters(dict(parameters or {}), rng)
        except ValueError as exc:
            raise BearingError(str(exc)) from None
        p = self.p
        self.model = MODEL_FINITE if p["film_model"] == "finite" else MODEL_SHORT
        if self.model == MODEL_FINITE:
            si = self._table.slice(p["inner.B"] / p["inner.D"])
            so = si if p["ring.fixed"] else self._table.slice(p["outer.B"] / p["outer.D"])
            self._slices = (si.coef, si.du, si.dalpha, si.eps_max, so.coef, so.du, so.dalpha, so.eps_max)
        else:
            dummy = np.zeros((len(FIELDS), 1, 1, 4, 4))
            self._slices = (dummy, 1.0, 1.0, 1.0, dummy, 1.0, 1.0, 1.0)
        pk = np.zeros(rd.N_PACKED)
        pv = pk[0:rd.N_PARAM]
        pv[rd.P_MR] = p["ring.m"]
        pv[rd.P_JR] = p["ring.J"]
        pv[rd.P_FIXED] = 1.0 if p["ring.fixed"] else 0.0
        pv[rd.P_ELASTIC] = 1.0 if p["mount.elastic"] else 0.0
        pv[rd.P_KX], pv[rd.P_KY] = p["mount.kx"], p["mount.ky"]
        pv[rd.P_DX], pv[rd.P_DY] = p["mount.dx"], p["mount.dy"]
        pv[rd.P_MB] = p["mount.m"]
        pv[rd.P_G] = p["gravity"]
        pv[rd.P_MODEL] = self.model
        pv[rd.P_H_SUB] = p["max_substep"]
        pv[rd.P_INPUTS_AT] = 0.0 if p["inputs_at"] == "step_start" else 1.0
        pv[rd.P_LIN] = 1.0 if effective_linearization(p) == "step" else 0.0
        pv[rd.P_RESIDUAL] = 1.0 if drift_residual_active(p) else 0.0
        self._geometry("inner", pk[rd.OFF_GI:rd.OFF_GO])
        self._geometry("outer", pk[rd.OFF_GO:rd.OFF_SCALE])
        c = max(p["inner.C"], p["outer.C"])
        pk[rd.OFF_SCALE:rd.OFF_SLICE] = [c, c, 1e4 * c, 1e4 * c, 1e3, c, c, 1e4 * c, 1e4 * c]
        sl = self._slices
        pk[rd.OFF_SLICE:rd.N_PACKED] = [sl[1], sl[2], sl[3], sl[5], sl[6], sl[7]]
        self.params = pk
        self._coef_i, self._coef_o = sl[0], sl[4]
        self.y = np.zeros(rd.N_STATE)
        active = [] if p["ring.fixed"] else [0, 1, 2, 3, 4]
        if p["mount.elastic"]:
            massless = p["mount.m"] + (p["ring.m"] if p["ring.fixed"] else 0.0) <= 0.0
            active += [5, 6] if massless else [5, 6, 7, 8]
        self.active = np.array(active if active else [0], dtype=np.int64)
        self.jac = np.zeros((len(self.active), len(self.active)))
        self.ws = np.zeros(rd.N_WS)
        self.inputs = np.zeros(rd.N_INPUTS)
        self.time = 0.0
        self._scratch = np.zeros(rd.SCRATCH_SIZE)
        self._iscratch = np.zeros(16, dtype=np.int64)
        self._results = np.zeros(rd.N_RESULTS)
        self._outputs = np.zeros(len(OUTPUT_NAMES))
        self._backup = np.zeros(rd.N_INPUTS + rd.N_STATE + self.jac.size + rd.N_WS + rd.N_RESULTS
                                + len(OUTPUT_NAMES))
        self._viscous = p["viscosity_model"] != "constant"
        self._set_viscosity(None)

    def _geometry(self, film, g):
        p = self.p
        g[G_D], g[G_B], g[G_C] = p[f"{film}.D"], p[f"{film}.B"], p[f"{film}.C"]
        g[G_EPS_C], g[G_KC], g[G_DC], g[G_MU] = (p["contact.eps"], p["contact.k"], p["contact.d"],
                                                 p["contact.mu"])

    def _set_viscosity(self, oil_temperature):
        try:
            ei, eo = film_viscosities(self.p, 373.15 if oil_temperature is None else float(oil_temperature))
        except (ValueError, OverflowError) as exc:
            raise BearingError(f"oil viscosity: {exc}") from None
        self.params[rd.OFF_GI + G_ETA] = ei
        self.params[rd.OFF_GO + G_ETA] = eo

    def _kernel(self, big_h, y, do_advance):
        return rd.step_kernel(self.model, self.params, self._coef_i, self._coef_o, self.inputs,
                              big_h, y, self.active, self.jac, self.ws, self._scratch,
                              self._iscratch, self._results, do_advance, GATHER, self._outputs)

    # ------------------------------------------------------------------ simulation
    def reset(self, t0: float = 0.0, journal=(0, 0, 0, 0, 0), housing=(0, 0, 0, 0),
              oil_temperature=None) -> None:
        """Ring concentric in the bore at rest (spin ``ring.omega0``), mount undeflected."""
        j = _finite_vector("journal input (x, y, vx, vy, omega)", journal, rd.N_JOURNAL)
        h = _finite_vector("housing input (x, y, vx, vy)", housing, rd.N_HOUSING)
        self._set_viscosity(oil_temperature)
        self.y[:] = 0.0
        self.y[0], self.y[1] = h[0], h[1]
        self.y[2], self.y[3] = h[2], h[3]
        self.y[4] = 0.0 if self.p["ring.fixed"] else self.p["ring.omega0"]
        nj, nh = rd.N_JOURNAL, rd.N_HOUSING
        self.inputs[0:nj] = j
        self.inputs[nj:2 * nj] = j
        self.inputs[2 * nj:2 * nj + nh] = h
        self.inputs[2 * nj + nh:] = h
        self.time = float(t0)
        self.ws[:] = 0.0
        status = self._kernel(0.0, self.y, False)
        if status != 0:
            raise BearingError(f"bearing initial state is invalid: {rd.STATUS_TEXT.get(status, status)}")

    def step(self, t: float, h: float, journal, housing=(0, 0, 0, 0), oil_temperature=None) -> None:
        """Advance from t to t + h.  ``journal``/``housing`` are the inputs of this step
        (the state at the step start or end, per parameter ``inputs_at``)."""
        if not (math.isfinite(h) and h > 0.0):
            raise BearingError(f"step size must be a positive finite number, got {h}")
        j = _finite_vector("journal input (x, y, vx, vy, omega)", journal, rd.N_JOURNAL)
        hs = _finite_vector("housing input (x, y, vx, vy)", housing, rd.N_HOUSING)
        if self._viscous:
            self._set_viscosity(oil_temperature)
        self.step_packed(t, h, j, hs)

    def step_packed(self, t: float, h: float, journal: np.ndarray, housing: np.ndarray) -> int:
        """Fast path of :meth:`step` for checked float arrays (journal 5, housing 4).  A failed
        step keeps nothing (the kernel restores its state, ring_dynamics.advance_kernel)."""
        status = rd.advance_kernel(self.model, self.params, self._coef_i, self._coef_o,
                                   self.inputs, journal, housing, h, self.y, self.active,
                                   self.jac, self.ws, self._scratch, self._iscratch,
                                   self._results, GATHER, self._outputs, self._backup)
        if status != 0:
            raise BearingError(f"bearing step t={t} s, h={h} s failed: "
                               f"{rd.STATUS_TEXT.get(status, status)}; the state is kept at t={self.time}")
        self.time = float(t + h)
        return status

    def derivatives(self, y: np.ndarray, journal, housing=(0, 0, 0, 0, 0, 0)):
        """For a monolithic integrator: d(y)/dt of the ring/mount states ``y`` (N_STATE) and
        the inner film force on the journal (Fx, Fy) [N], for the journal state
        (x, y, vx, vy, omega) and housing (x, y, vx, vy[, ax, ay]).  No state is changed.

        With a massless elastic mount the entries 7-8 of ``y`` are algebraic (the mount rate);
        they are returned in ``dy[5:7]`` and their own derivatives are zero."""
        j = np.asarray(journal, dtype=float)
        h6 = np.zeros(6)
        h6[:len(housing)] = housing
        dy = np.zeros(rd.N_STATE)
        res = np.zeros(2 * N_RES)
        yy = np.array(y, dtype=float)
        status = rd.derivatives_kernel(self.model, self.params, self._coef_i, self._coef_o, yy, j,
                                       h6, self._scratch, res, dy)
        if status != 0:
            raise BearingError(f"bearing derivatives failed: {rd.STATUS_TEXT.get(status, status)}")
        return dy, res[R_FX], res[R_FY]

    def evaluate_outputs(self, y: np.ndarray, journal, housing=(0, 0, 0, 0)) -> np.ndarray:
        """All outputs (OUTPUT_NAMES order) at state ``y`` for the given journal and housing
        state, without stepping; the core's own state and outputs are left unchanged."""
        j = _finite_vector("journal input (x, y, vx, vy, omega)", journal, rd.N_JOURNAL)
        h = _finite_vector("housing input (x, y, vx, vy)", housing, rd.N_HOUSING)
        saved = (self.inputs.copy(), self._outputs.copy(), self._results.copy())
        nj, nh = rd.N_JOURNAL, rd.N_HOUSING
        self.inputs[0:nj] = j
        self.inputs[nj:2 * nj] = j
        self.inputs[2 * nj:2 * nj + nh] = h
        self.inputs[2 * nj + nh:] = h
        try:
            status = self._kernel(0.0, np.array(y, dtype=float), False)
            out = self._outputs.copy()
        finally:
            self.inputs[:], self._outputs[:], self._results[:] = saved
        if status != 0:
            raise BearingError(f"bearing outputs failed: {rd.STATUS_TEXT.get(status, status)}")
        return out

    def initial_state(self, housing=(0, 0, 0, 0)) -> np.ndarray:
        """The state vector :meth:`reset` starts from (ring concentric in the bore)."""
        y = np.zeros(rd.N_STATE)
        y[0:4] = np.asarray(housing, dtype=float)[0:4]
        y[4] = 0.0 if self.p["ring.fixed"] else self.p["ring.omega0"]
        return y

    # ------------------------------------------------------------------ results
    def outputs(self) -> np.ndarray:
        """All outputs in :data:`OUTPUT_NAMES` order (flags as 0.0/1.0)."""
        return self._outputs.copy()

    def output(self, name: str) -> float:
        return float(self._outputs[_OUT_INDEX[name]])

    def film_results(self):
        """Raw results of the inner and outer film (film_global R_* layout)."""
        return self._results[0:N_RES].copy(), self._results[N_RES:2 * N_RES].copy()

    @property
    def viscosities(self) -> tuple[float, float]:
        return float(self.params[rd.OFF_GI + G_ETA]), float(self.params[rd.OFF_GO + G_ETA])

    # ------------------------------------------------------------------ state
    def get_state(self):
        """Every hidden state (copies); restoring it gives a bitwise identical continuation."""
        return (self.y.copy(), self.inputs.copy(), self.time, self._outputs.copy(),
                self._results.copy(), self.jac.copy(), self.ws.copy(),
                self.params[rd.OFF_GI + G_ETA], self.params[rd.OFF_GO + G_ETA])

    def set_state(self, state) -> None:
        y, inputs, t, out, results, jac, ws, ei, eo = state
        self.y[:] = y
        self.inputs[:] = inputs
        self.time = float(t)
        self._outputs[:] = out
        self._results[:] = results
        self.jac[:] = jac
        self.ws[:] = ws
        self.params[rd.OFF_GI + G_ETA] = ei
        self.params[rd.OFF_GO + G_ETA] = eo


__all__ = ["FloatingRingBearingCore", "BearingError", "OUTPUT_NAMES", "PARAMETERS"]
