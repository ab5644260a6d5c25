"""An independent Laval rotor FMU for the third-party host tests (its own code: pythonfmu and the
standard library only, nothing of frb-cosim).

The disc of a Laval (Jeffcott) rotor, cut at the disc: mass m, unbalance U = m e at the rotor
angle phi, gravity along -y, and the forces of the two bearings (left, right) acting on it.
The shaft halves up to the journals and the journals themselves are not modelled here; they
belong to the bearings (FloatingRingBearing with coupling_point = "shaft": each bearing carries
its journal's mass and its half of the shaft stiffness). Speed profile omega = omega0 +
alpha t, phi = omega0 t + alpha t^2 / 2.

    m x'' = Fx_left + Fx_right + U (omega^2 cos phi + alpha sin phi)
    m y'' = Fy_left + Fy_right + U (omega^2 sin phi - alpha cos phi) - m g

The bearing forces are inputs held over the macro step (zero-order hold); the disc is
integrated with classical RK4 at sub-steps of at most rk4_step. Outputs: the disc's motion
(what both bearings' shaft.x .. shaft.vy inputs take), omega and phi.
"""
import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class LavalDiscRotor(Fmi2Slave):
    author = "frb-cosim tests (independent host rotor)"
    description = "Laval rotor disc with unbalance and gravity; bearing forces in, disc motion out"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.m = 0.1
        self.U = 2.0e-7
        self.g = 9.81
        self.omega0 = 0.0
        self.alpha = 2.0 * math.pi * 400.0
        self.rk4_step = 1.0e-6
        self.x = self.y = self.vx = self.vy = 0.0
        self.omega = self.phi = 0.0
        self.F = [0.0, 0.0, 0.0, 0.0]
        for name, unit in (("m", "kg"), ("U", "kg.m"), ("g", "m/s2"), ("omega0", "rad/s"),
                           ("alpha", "rad/s2"), ("rk4_step", "s")):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
        for k, name in enumerate(("left.Fx", "left.Fy", "right.Fx", "right.Fy")):
            self.register_variable(Real(name, causality=Fmi2Causality.input,
                                        getter=lambda k=k: self.F[k],
                                        setter=lambda v, k=k: self.F.__setitem__(k, v)))
        for name in ("x", "y", "vx", "vy"):
            self.register_variable(Real(f"disc.{name}", causality=Fmi2Causality.output,
                                        initial=Fmi2Initial.exact, getter=lambda n=name: getattr(self, n)))
        self.register_variable(Real("omega", causality=Fmi2Causality.output, initial=Fmi2Initial.exact))
        self.register_variable(Real("phi", causality=Fmi2Causality.output, initial=Fmi2Initial.exact))

    def exit_initialization_mode(self):
        self.omega = self.omega0
        self.phi = 0.0

    def _acc(self, t, fx, fy):
        w = self.omega0 + self.alpha * t
        ph = self.omega0 * t + 0.5 * self.alpha * t * t
        c, s = math.cos(ph), math.sin(ph)
        ax = (fx + self.U * (w * w * c + self.alpha * s)) / self.m
        ay = (fy + self.U * (w * w * s - self.alpha * c)) / self.m - self.g
        return ax, ay

    def do_step(self, current_time, step_size):
        fx, fy = self.F[0] + self.F[2], self.F[1] + self.F[3]
        n = max(1, int(math.ceil(step_size / self.rk4_step - 1e-9)))
        h = step_size / n
        x, y, vx, vy = self.x, self.y, self.vx, self.vy
        t = current_time
        for _ in range(n):
            a1x, a1y = self._acc(t, fx, fy)
            a2x, a2y = self._acc(t + 0.5 * h, fx, fy)  # forces held: k2 = k3 in the accelerations
            a4x, a4y = self._acc(t + h, fx, fy)
            # RK4 on (x, v) with a(t) independent of the state: k1..k4 of the positions are
            # v, v + h/2 a1, v + h/2 a2, v + h a2
            x += h * (vx + h / 6.0 * (a1x + 2.0 * a2x))
            y += h * (vy + h / 6.0 * (a1y + 2.0 * a2y))
            vx += h / 6.0 * (a1x + 4.0 * a2x + a4x)
            vy += h / 6.0 * (a1y + 4.0 * a2y + a4y)
            t += h
        self.x, self.y, self.vx, self.vy = x, y, vx, vy
        t1 = current_time + step_size
        self.omega = self.omega0 + self.alpha * t1
        self.phi = self.omega0 * t1 + 0.5 * self.alpha * t1 * t1
        return True
