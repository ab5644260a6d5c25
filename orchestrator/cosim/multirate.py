"""Multi-rate macro steps: components with their own ``macro_step`` H_c = r_c H (docs/system_file.md).

The system macro step H is the base grid t_k = t0 + k H. A component of rate r steps at the base
steps k with k % r == 0, from t_k to T1 = min(t_k + r H, stop_time). At such a base step the
components that step are stepped slowest first, then in Gauss-Seidel order (plan.gauss_seidel_order
sorts the order that way), each rate group with :func:`~.algorithms.gauss_seidel_step` over its
own connections (same-rate couplings as in a single-rate run: fresh outputs from components
stepped before, stale ones otherwise; the master's extrapolation only in the group of rate 1).
The connections between groups of different rates:

* slower -> faster (``rate_coupling``): the slower source has already stepped over a window
  [T0, T1] that contains the faster component's step [t, t + h]; "interpolate" gives the faster
  component y(T0) + (t + h - T0) / (T1 - T0) (y(T1) - y(T0)), the source's output interpolated to
  the end of its step (a Gauss-Seidel input from a component stepped before); "hold" gives
  y(T1), the source's latest output, over the whole window;
* faster -> slower: the slower component gets the trapezoidal mean over its previous window
  [t - H_c, t] of the faster source's outputs on the base grid (as the faster components saw
  them, i.e. a slower-still source interpolated or held), at its first step the initial value.

Results are recorded on the output grid, which the system file makes a multiple of every H_c, so
every component has reached the output time when a row is written. A run whose components all
have rate 1 never comes here (the single-rate loop runs unchanged).
"""
from __future__ import annotations

import math

import numpy as np

from orchestrator.cosim.algorithms import gauss_seidel_step
from orchestrator.cosim.plan import FmuPlan
from orchestrator.cosim.system_file import component_rates


class _Group:
    """The components of one rate: their restricted plans, cross-rate inputs and window."""

    __slots__ = ("rate", "names", "plans", "slow_in", "fast_dst", "fast_src", "fast_pos", "out_idx",
                 "out_hold", "T0", "T1", "y0", "slope", "icpt", "consumers", "acc0", "acc_len")

    def __init__(self, rate):
        self.rate = rate
        self.names, self.plans = [], []
        self.T0 = self.T1 = 0.0
        self.acc_len = 0.0
        #: the faster groups' inputs from this group's outputs: [src, hold, icpt_sub, slope_sub]
        #: (the straight line through its window's ends, slope 0 where held; set at its step)
        self.consumers = []


class MultiRate:
    """The multi-rate loop's state over one run (module doc); :meth:`step` takes base step k."""

    def __init__(self, sysm, plans, t0: float, t_end: float, h0: float):
        d = sysm.d
        self.rates = rates = component_rates(d)
        self.t0, self.t_end, self.h0 = t0, t_end, h0
        self.Y, self.U = sysm.Y, sysm.U
        self.sysm = sysm
        m = d.master
        coupling = {n: (c.rate_coupling or m.rate_coupling) for n, c in d.components.items()}
        by_rate: dict[int, _Group] = {}
        for n in sysm.order:
            by_rate.setdefault(rates[n], _Group(rates[n]))
        self.groups = [by_rate[r] for r in sorted(by_rate, reverse=True)]
        group_of = {n: by_rate[rates[n]] for n in sysm.order}
        pos = {n: i for i, n in enumerate(sysm.order)}
        self.full_plans = plans
        for pl, n in zip(plans, sysm.order):
            g = group_of[n]
            conns = sysm.conn_of[n]
            same = np.array([rates[c.src_component] == rates[n] for c in conns], dtype=bool)
            fresh = np.array([pos[c.src_component] < pos[n] for c in conns], dtype=bool)
            g.names.append(n)
            g.plans.append(FmuPlan(pl.inst, sysm.dst_of[n][same], sysm.src_of[n][same], fresh[same]))
        for g in self.groups:
            slow: dict[int, tuple] = {}  # source rate -> (dst, src, hold) lists
            fd, fs = [], []
            for n in g.names:
                for c, du, sy in zip(sysm.conn_of[n], sysm.dst_of[n], sysm.src_of[n]):
                    rs = rates[c.src_component]
                    if rs > g.rate:
                        e = slow.setdefault(rs, ([], [], []))
                        e[0].append(du)
                        e[1].append(sy)
                        e[2].append(coupling[c.src_component] == "hold")
                    elif rs < g.rate:
                        fd.append(du)
                        fs.append(sy)
            g.slow_in = []
            for rs, e in slow.items():
                src = np.array(e[1], dtype=np.intp)
                line = [src, np.array(e[2], dtype=bool), self.Y[src].copy(), np.zeros(len(src))]
                by_rate[rs].consumers.append(line)
                g.slow_in.append((np.array(e[0], dtype=np.intp), line))
            g.fast_dst, g.fast_src = np.array(fd, dtype=np.intp), np.array(fs, dtype=np.intp)
            g.out_idx = np.concatenate([np.arange(sysm.out_slice[n].start, sysm.out_slice[n].stop, dtype=np.intp)
                                        for n in g.names])
            g.out_hold = np.concatenate([np.full(sysm.out_slice[n].stop - sysm.out_slice[n].start,
                                                 coupling[n] == "hold") for n in g.names]).astype(bool)
            g.y0 = self.Y.copy()
        # the faster-to-slower means need the sources' outputs as seen on the base grid: only
        # those (avg_idx), with the ones of slowed groups interpolated (or held) to the base time
        self.avg_idx = np.unique(np.concatenate([g.fast_src for g in self.groups] + [np.zeros(0, np.intp)]))
        self.averaging = bool(len(self.avg_idx))
        self.avg_slow = []
        self.acc = np.zeros(len(self.avg_idx))  # the running trapezoidal integral of those outputs
        for g in self.groups:
            g.fast_pos = np.searchsorted(self.avg_idx, g.fast_src)
            g.acc0 = self.acc.copy()
            g.slope = np.zeros_like(self.Y)
            g.icpt = self.Y.copy()
            if g.rate > 1:
                inside = np.isin(self.avg_idx, g.out_idx)
                if inside.any():
                    idx = self.avg_idx[inside]
                    hold = g.out_hold[np.searchsorted(g.out_idx, idx)]
                    self.avg_slow.append((g, np.flatnonzero(inside), idx, hold))
        self.Yt_prev = self._seen(t0)  # the avg_idx outputs as seen at the last base time

    # ---------------------------------------------------------------- the values seen at time t
    def _interp(self, g: _Group, idx, hold, tau: float) -> np.ndarray:
        """Outputs ``idx`` of group ``g`` (stepped over [T0, T1]) at tau: interpolated, or held
        at y(T1) where ``hold``."""
        return np.where(hold, self.Y[idx], g.icpt[idx] + g.slope[idx] * tau)

    def _stepped(self, g: _Group) -> None:
        """After group g stepped over [T0, T1]: the line y0 + (t - T0) (y1 - y0) / (T1 - T0) of
        its outputs, and its consumers' pieces of it (slope 0, y1 where held)."""
        Y = self.Y
        np.subtract(Y, g.y0, out=g.slope)
        g.slope /= g.T1 - g.T0
        np.multiply(g.slope, -g.T0, out=g.icpt)
        g.icpt += g.y0
        for line in g.consumers:
            src, hold = line[0], line[1]
            line[2] = np.where(hold, Y[src], g.icpt[src])
            line[3] = np.where(hold, 0.0, g.slope[src])

    def _seen(self, t: float) -> np.ndarray:
        """The outputs ``avg_idx`` as the components see them at base time t: those of slowed
        groups interpolated (or held) to t."""
        Yt = self.Y[self.avg_idx]
        for g, pos, idx, hold in self.avg_slow:
            Yt[pos] = self._interp(g, idx, hold, t)
        return Yt

    # ---------------------------------------------------------------- one base step
    def step(self, k: int, t: float, h: float, hist, p: int, nonfinite) -> None:
        """Base step k from t to t + h: the groups due at k, slowest first (module doc)."""
        Y, U = self.Y, self.U
        for g in self.groups:
            r = g.rate
            if k % r:
                continue
            T1 = t + h if r == 1 else min(self.t0 + (k + r) * self.h0, self.t_end)
            if len(g.fast_dst):  # faster sources: their mean over the last window
                if g.acc_len > 0:
                    U[g.fast_dst] = (self.acc[g.fast_pos] - g.acc0[g.fast_pos]) / g.acc_len
                else:
                    U[g.fast_dst] = self.Yt_prev[g.fast_pos]
            for dst, line in g.slow_in:  # slower sources: at the end of this step
                U[dst] = line[2] + line[3] * T1
            if r > 1:
                g.y0[:] = Y
                g.acc0[:] = self.acc
                g.acc_len = 0.0
            g.T0, g.T1 = t, T1
            gauss_seidel_step(g.plans, Y, U, hist, p if r == 1 else 0, nonfinite, t, T1 - t)
            if g.consumers or (r > 1 and self.avg_slow):
                self._stepped(g)
        if not self.averaging:
            return
        Yt = self._seen(t + h)
        self.acc += 0.5 * h * (self.Yt_prev + Yt)
        for g in self.groups:
            if g.rate > 1:
                g.acc_len += h
        self.Yt_prev = Yt

    def add_fmi_time(self) -> None:
        """Book the restricted plans' FMI time on the run's plans (the summary reads those)."""
        by_inst = {id(pl.inst): pl for pl in self.full_plans}
        for g in self.groups:
            for gp in g.plans:
                by_inst[id(gp.inst)].fmi_time += gp.fmi_time
                gp.fmi_time = 0.0


def multirate_steps(sim, sysm, plans, p: int, hist, record, bar, sigint, clock, nonfinite) -> None:
    """The fixed base steps of a multi-rate run up to stop_time, a results row every
    output_interval; ``clock`` ends at the last good base step (master._fixed_steps' contract)."""
    t0, t_end, h0 = sim.start_time, sim.stop_time, sim.macro_step
    every = max(1, int(round(sim.output_interval / h0)))
    n_steps = int(math.ceil((t_end - t0) / h0 - 1e-9))
    mr = MultiRate(sysm, plans, t0, t_end, h0)
    k = 0
    try:
        while k < n_steps:
            if sigint.flag:
                raise KeyboardInterrupt
            t = t0 + k * h0
            h = min(h0, t_end - t) if k == n_steps - 1 else h0
            mr.step(k, t, h, hist, p, nonfinite)
            k += 1
            t = t0 + k * h0 if k < n_steps else t_end
            if p:
                hist.push(t)
            if k % every == 0 or k == n_steps:
                record(t)
                bar.update(t)
    finally:
        mr.add_fmi_time()
        clock.t = t0 if k == 0 else (t0 + k * h0 if k < n_steps else t_end)
        clock.steps = k
