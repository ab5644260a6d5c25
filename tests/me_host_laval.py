"""An independent Model Exchange host: the Laval rotor of [Schweizer] App. C.2.1 as plain Python
ODE code, coupled to two instances of FloatingRingBearingME.fmu (FMI 3.0) through fmpy's
low-level fmi3 calls, integrated as one ODE by scipy's stiff solvers.

It imports nothing from this project (no fmu_rotor, no fmu_bearing, no orchestrator): the rotor
is written here from the data of examples/laval_rotor_c21.toml, the bearing is only the FMU.

Rotor (examples/laval_rotor_c21.toml): disc m_d = 0.1 kg at mid-span of a massless shaft of
mid-span stiffness c = 3e6 N/m between two journals of m_j = 0.799 g; the shaft's tilts carry no
inertia and are condensed out, so the journals are pinned ends and the shaft is one spring
between the disc and the journals' mean position: with s = r_d - (r_L + r_R) / 2,

    m_d r_d'' = -c s + f_u - m_d g e_y
    m_j r_L'' = c s / 2 + F_L - m_j g e_y          (the same for R)

(the static reactions of a simply supported beam loaded at mid-span: half of c s at each end).
Unbalance m e = 0.2 g mm at phase 0: f_u = m e (W^2 cos p + a sin p, W^2 sin p - a cos p) with the
run-up W(t) = W1 t / T, p = W1 t^2 / (2 T), a = W1 / T (0 -> 4000 Hz in T = 10 s). Gravity 9.81
along -y on disc and journals (on the rings: the bearing parameter ``gravity``). Start at rest,
undeflected (the reference starts there too: a free-free shaft has no static deflection to solve).
"""
from __future__ import annotations

import ctypes
import math

import numpy as np

M_DISC = 0.1            # kg
M_JOURNAL = 0.799e-3    # kg
C_SHAFT = 3.0e6         # N/m
UNBALANCE = 0.2e-3 * 1e-3  # kg m (0.2 g mm)
GRAVITY = 9.81          # m/s^2
W_END = 2.0 * math.pi * 4000.0  # rad/s
T_RAMP = 10.0           # s

#: the bearing parameters of examples/laval_rotor_c21_frb.toml (both bearings)
BEARING_PARAMETERS = {
    "inner.D": 6.0e-3, "inner.B": 3.6e-3, "inner.C": 11.4e-6, "inner.eta": 0.010,
    "outer.D": 9.5e-3, "outer.B": 6.15e-3, "outer.C": 31.825e-6, "outer.eta": 0.015,
    "ring.m": 2.047e-3, "ring.J": 3.237e-8, "gravity": 9.81,
}
JOURNAL_INPUTS = ("journal.x", "journal.y", "journal.vx", "journal.vy", "journal.omega")
N_ROTOR = 12  # disc, left and right journal: x, y, vx, vy each


def speed(t):
    """(W [rad/s], phase p [rad], dW/dt [rad/s^2]) of the run-up."""
    a = W_END / T_RAMP
    return a * t, 0.5 * a * t * t, a


class MeBearing:
    """One instance of the bearing ME FMU through the raw fmi3 functions (preallocated arrays)."""

    def __init__(self, fmu3_model_cls, md, unzipped, name, parameters, logger_messages):
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.n = len(md.derivatives)
        self.m = fmu3_model_cls(guid=md.guid, unzipDirectory=unzipped,
                                modelIdentifier=md.modelExchange.modelIdentifier, instanceName=name)

        def log(instance_env, status, category, message):
            logger_messages.append((name, int(status), message.decode("utf-8", "replace")))

        self.m.instantiate(loggingOn=True, logMessage=log)
        self.m.enterInitializationMode()
        real = [(self.vr[k], float(v)) for k, v in parameters.items() if isinstance(v, float)]
        self.m.setFloat64([r for r, _ in real], [v for _, v in real])
        self.m.exitInitializationMode()
        self.m.enterContinuousTimeMode()
        self._vr_in = (ctypes.c_uint32 * 5)(*[self.vr[k] for k in JOURNAL_INPUTS])
        self._vr_f = (ctypes.c_uint32 * 2)(self.vr["journal.Fx"], self.vr["journal.Fy"])
        self._u = (ctypes.c_double * 5)()
        self._x = (ctypes.c_double * self.n)()
        self._dx = (ctypes.c_double * self.n)()
        self._f = (ctypes.c_double * 2)()
        self._set = self.m.fmi3SetFloat64
        self._get = self.m.fmi3GetFloat64
        self._set_x = self.m.fmi3SetContinuousStates
        self._get_dx = self.m.fmi3GetContinuousStateDerivatives
        self._set_t = self.m.fmi3SetTime
        self._c = self.m.component
        self.n_eval = 0

    def initial_states(self):
        self.m.fmi3GetContinuousStates(self._c, self._x, self.n)
        return np.array(self._x[:])

    def evaluate(self, t, journal, x):
        """d(x)/dt and the film force (Fx, Fy) on the journal for the journal state
        (x, y, vx, vy, omega) and the bearing states x."""
        u = self._u
        u[0], u[1], u[2], u[3], u[4] = journal
        self._set_t(self._c, t)
        self._set(self._c, self._vr_in, 5, u, 5)
        self._x[:] = x
        self._set_x(self._c, self._x, self.n)
        self._get_dx(self._c, self._dx, self.n)
        self._get(self._c, self._vr_f, 2, self._f, 2)
        self.n_eval += 1
        return self._dx[:], self._f[0], self._f[1]

    def free(self):
        self.m.terminate()
        self.m.freeInstance()


class LavalMeSystem:
    """The rotor above with a left and a right :class:`MeBearing`: ``rhs(t, z)`` for one ODE."""

    def __init__(self, left: MeBearing, right: MeBearing):
        self.left, self.right = left, right
        self.nb = left.n
        self.z0 = np.concatenate([np.zeros(N_ROTOR), left.initial_states(), right.initial_states()])

    def rhs(self, t, z):
        dz = np.empty_like(z)
        w, p, a = speed(t)
        xd, yd, vxd, vyd, xl, yl, vxl, vyl, xr, yr, vxr, vyr = z[:N_ROTOR]
        nb = self.nb
        dbl, fxl, fyl = self.left.evaluate(t, (xl, yl, vxl, vyl, w), z[N_ROTOR:N_ROTOR + nb])
        dbr, fxr, fyr = self.right.evaluate(t, (xr, yr, vxr, vyr, w), z[N_ROTOR + nb:])
        sx = C_SHAFT * (xd - 0.5 * (xl + xr))
        sy = C_SHAFT * (yd - 0.5 * (yl + yr))
        fux = UNBALANCE * (w * w * math.cos(p) + a * math.sin(p))
        fuy = UNBALANCE * (w * w * math.sin(p) - a * math.cos(p))
        dz[0:4] = (vxd, vyd, (-sx + fux) / M_DISC, (-sy + fuy) / M_DISC - GRAVITY)
        dz[4:8] = (vxl, vyl, (0.5 * sx + fxl) / M_JOURNAL, (0.5 * sy + fyl) / M_JOURNAL - GRAVITY)
        dz[8:12] = (vxr, vyr, (0.5 * sx + fxr) / M_JOURNAL, (0.5 * sy + fyr) / M_JOURNAL - GRAVITY)
        dz[N_ROTOR:N_ROTOR + nb] = dbl
        dz[N_ROTOR + nb:] = dbr
        return dz

    def jac_sparsity(self):
        """Which states each derivative depends on (the FMUs' states only through their own
        bearing's journal): lets the solver's finite-difference Jacobian perturb groups of columns."""
        nb, n = self.nb, N_ROTOR + 2 * self.nb
        s = np.zeros((n, n), dtype=bool)
        s[0:N_ROTOR, 0:N_ROTOR] = True
        for j0, b0 in ((4, N_ROTOR), (8, N_ROTOR + nb)):
            rows = list(range(j0, j0 + 4)) + list(range(b0, b0 + nb))
            cols = list(range(j0, j0 + 4)) + list(range(b0, b0 + nb))
            s[np.ix_(rows, cols)] = True
        return s


def simulate(fmu_path, stop_time, output_interval, *, method="BDF", rtol=1e-6, atol_scale=1e-6,
             messages=None):
    """Run the coupled system from 0 to ``stop_time``; return (times, disc x, disc y, info)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Model
    from scipy.integrate import solve_ivp

    messages = [] if messages is None else messages
    md = read_model_description(fmu_path)
    unzipped = extract(fmu_path)
    left = MeBearing(FMU3Model, md, unzipped, "left", BEARING_PARAMETERS, messages)
    right = MeBearing(FMU3Model, md, unzipped, "right", BEARING_PARAMETERS, messages)
    try:
        system = LavalMeSystem(left, right)
        c = BEARING_PARAMETERS["inner.C"]
        # absolute tolerances: atol_scale times the clearance (positions), 1e4 C/s (velocities),
        # 1e3 rad/s (ring spin); the rotor's the same for its positions and velocities
        scale = np.concatenate([np.tile([c, c, 1e4 * c, 1e4 * c], 3),
                                np.tile([c, c, 1e4 * c, 1e4 * c, 1e3, c, c, 1e4 * c, 1e4 * c], 2)])
        n_out = int(round(stop_time / output_interval))
        t_eval = output_interval * np.arange(n_out + 1)
        sol = solve_ivp(system.rhs, (0.0, stop_time), system.z0, method=method, t_eval=t_eval,
                        rtol=rtol, atol=atol_scale * scale, jac_sparsity=system.jac_sparsity())
        info = {"status": sol.status, "message": sol.message, "nfev": sol.nfev, "njev": sol.njev,
                "nlu": sol.nlu, "fmu_evaluations": left.n_eval + right.n_eval,
                "ring_omega_left": float(sol.y[N_ROTOR + 4, -1]) if sol.y.size else float("nan")}
        return sol.t, sol.y[0], sol.y[1], info
    finally:
        left.free()
        right.free()
