"""Macro-step control: local error estimate, rollback through fmi2GetFMUstate / fmi2SetFMUstate.

The error of a step is estimated either from the difference between the coupling outputs after
the step and their extrapolation from the previous accepted samples, or by step doubling; a step
with error > 1 is rolled back and retried with a smaller step, unless it is at ``min_step``.
"""
from __future__ import annotations

import numpy as np


class _Snapshot:
    """The FMU states and the buffers Y, U at the start of the step being tried."""

    def __init__(self, insts, Y, U):
        self.insts = insts
        self.states = [None] * len(insts)
        self.Y, self.U = Y, U
        self.Ysave, self.Usave = Y.copy(), U.copy()

    def save(self):
        for i, x in enumerate(self.insts):
            if self.states[i] is not None:
                x.free_state(self.states[i])
            self.states[i] = x.get_state()
        self.Ysave[:], self.Usave[:] = self.Y, self.U

    def restore(self):
        for i, x in enumerate(self.insts):
            x.set_state(self.states[i])
        self.Y[:], self.U[:] = self.Ysave, self.Usave

    def free(self):
        for i, x in enumerate(self.insts):
            if self.states[i] is not None:
                x.free_state(self.states[i])


def _step_error(m, q, macro_step, hist, snapshot, t, ht, floor, Y) -> float:
    """Take the step t -> t + ht and return its error estimate relative to the tolerance."""
    macro_step(t, ht)
    if m.estimator == "extrapolation":
        if hist.n < 2:
            return 0.0  # first step: nothing to compare with
        pred = hist.extrapolate(t + ht, q)
        return float(np.max(np.abs(Y - pred) / floor)) / m.tolerance if Y.size else 0.0
    Yfull = Y.copy()
    snapshot.restore()
    macro_step(t, 0.5 * ht)
    hist.push(t + 0.5 * ht)
    macro_step(t + 0.5 * ht, 0.5 * ht)
    err = float(np.max(np.abs(Y - Yfull) / floor)) / m.tolerance if Y.size else 0.0
    return err / (2.0 ** q - 1.0)


def controlled_steps(d, insts, macro_step, hist, record, scale, sigint, bar, Y, U, mask):
    """Run [start_time, stop_time] with step control; returns (t, accepted steps, rejected steps)."""
    sim, m = d.simulation, d.master
    t0, t_end, dt_out = sim.start_time, sim.stop_time, sim.output_interval
    for x in insts:
        if not x.loaded.can_get_state:
            raise ValueError(f"[master.step_control] needs fmi2GetFMUstate, which FMU {x.name!r} "
                             f"({x.loaded.model_identifier}) does not support")
    q = 2 if m.estimator == "doubling" else max(1, m.extrapolation + 1)  # order of the error estimate
    expo = 1.0 / (q + 1)
    h = sim.macro_step
    t = t0
    steps = rejected = 0
    next_out = t0 + dt_out
    snapshot = _Snapshot(insts, Y, U)
    np.maximum(scale, np.abs(Y), out=scale)
    just_rejected = False
    try:
        while t < t_end - 1e-12 * max(1.0, abs(t_end)):
            if sigint.flag:
                raise KeyboardInterrupt
            snapshot.save()
            saved = hist.save()
            ht = min(h, t_end - t, next_out - t)
            floor = np.where(mask & (scale > 0), scale, np.inf)
            err = _step_error(m, q, macro_step, hist, snapshot, t, ht, floor, Y)
            if err <= 1.0 or ht <= m.min_step * (1 + 1e-12):
                t = t + ht
                steps += 1
                hist.push(t)
                np.maximum(scale, np.abs(Y), out=scale)
                if t >= next_out - 1e-9 * dt_out or t >= t_end - 1e-12:
                    record(t)
                    next_out += dt_out
                    bar.update(t)
                fac = 2.0 if err == 0.0 else min(2.0, max(0.2, 0.9 * err ** -expo))
                if just_rejected:  # no growth right after a rejection
                    fac = min(fac, 1.0)
                just_rejected = False
                if ht >= h * (1 - 1e-9) or fac < 1:  # a step cut short by the output grid keeps h
                    h = min(m.max_step, max(m.min_step, ht * fac))
            else:
                rejected += 1
                just_rejected = True
                snapshot.restore()
                hist.restore(saved)
                h = max(m.min_step, ht * max(0.2, 0.9 * err ** -expo))
    finally:
        snapshot.free()
        bar.set(t)
    return t, steps, rejected
