"""Figures of the linear analysis: Campbell diagram, mode shapes, stability map.

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot (no global
state, the process backend untouched); save it with ``fig.savefig(path)``.  Shaft speed on the
x axes in rpm (``speed_unit="rpm"``) or Hz (``"hz"``), frequencies in Hz, one colour per tracked
mode (the tracks of :mod:`orchestrator.analysis.campbell` / the stability map's ``tracked``).
"""
from __future__ import annotations

import math

import numpy as np

_SPEED_UNITS = {"rpm": (30.0 / math.pi, "shaft speed [rpm]"), "hz": (0.5 / math.pi, "shaft speed [Hz]")}


def _speed_unit(speed_unit):
    key = str(speed_unit).lower()
    if key not in _SPEED_UNITS:
        raise ValueError(f"speed_unit must be 'rpm' or 'hz', got {speed_unit!r}")
    return _SPEED_UNITS[key]


def _figure(figsize):
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout="constrained")


def _colour(k):
    import matplotlib

    return matplotlib.colormaps["tab10"](k % 10)


def _fmt_speed(w, speed_unit):
    fac, _ = _speed_unit(speed_unit)
    return f"{w * fac:,.0f} rpm" if speed_unit.lower() == "rpm" else f"{w * fac:,.1f} Hz"


def campbell_figure(c, speed_unit: str = "rpm", orders=(1.0, 0.5), max_frequency_hz: float | None = None,
                    log_dec_panel: bool = True, measured=None):
    """Campbell diagram: damped natural frequency [Hz] of each tracked mode against shaft speed,
    forward whirl filled circles, backward open squares, unstable points (log dec < 0) ringed in
    red, order lines, forward critical speeds (1x crossings) as black diamonds listed in the
    legend; below, the log decrement of the same modes (``log_dec_panel``).  ``measured``: optional
    iterable of (label, shaft speeds [rad/s], frequencies [Hz]) drawn as black-edged dots (e.g.
    the sub-synchronous tracks a run-up classification found)."""
    fac, xlabel = _speed_unit(speed_unit)
    fig = _figure((10.0, 8.0 if log_dec_panel else 5.5))
    if log_dec_panel:
        ax, bx = fig.subplots(2, 1, sharex=True, height_ratios=(2.2, 1.0))
    else:
        ax, bx = fig.subplots(1, 1), None
    x = c.speeds * fac
    for k in range(c.n_modes):
        col = _colour(k)
        f = c.frequency_hz[:, k]
        fw = c.forward[:, k] & np.isfinite(f)
        bw = ~c.forward[:, k] & np.isfinite(f)
        ax.plot(x, f, "-", color=col, lw=1.2, label=f"mode {k + 1}")
        ax.plot(x[fw], f[fw], "o", color=col, ms=3.5)
        ax.plot(x[bw], f[bw], "s", mfc="none", color=col, ms=3.5)
        if bx is not None:
            bx.plot(x, c.log_dec[:, k], "-", color=col, lw=1.2)
    un = np.isfinite(c.frequency_hz) & (c.log_dec < 0)
    if un.any():
        X = np.repeat(x[:, None], c.n_modes, axis=1)
        ax.plot(X[un], c.frequency_hz[un], "o", ms=8, mfc="none", mec="red", mew=1.2,
                label="unstable (log dec < 0)")
    ax.plot([], [], "ko", ms=3.5, label="forward whirl")
    ax.plot([], [], "ks", mfc="none", ms=3.5, label="backward whirl")
    styles = {1.0: "--", 0.5: ":"}
    for o in orders:
        ax.plot(x, o * c.speeds / (2 * math.pi), styles.get(o, "-."), color="0.35", lw=1.0,
                label=f"{o:g}x")
    for j, (label, ws, fs) in enumerate(measured or ()):
        ax.plot(np.asarray(ws, dtype=float) * fac, np.asarray(fs, dtype=float), "o", ms=4, mfc=_colour(j + 3),
                mec="k", mew=0.6, ls="none", label=f"measured: {label}")
    crit = c.critical_speeds(1.0)
    for j, cs in enumerate(crit):
        ax.plot(cs["speed_rad_s"] * fac, cs["frequency_hz"], "D", color="k", ms=7, mfc="yellow",
                label=(f"critical speed, mode {cs['mode']}: {_fmt_speed(cs['speed_rad_s'], speed_unit)}"))
    top = max_frequency_hz
    if top is None:
        fin = c.frequency_hz[np.isfinite(c.frequency_hz)]
        top = 1.05 * float(fin.max()) if fin.size else 1.0
    ax.set_ylim(0.0, top)
    ax.set_xlim(min(0.0, float(x[0])), float(x[-1]))
    ax.set_ylabel("damped natural frequency [Hz]")
    what = ("floating ring bearings, linearized (inner + outer film, ring as DOF)"
            if c.bearing_model == "frb" else "rotor file's linear bearing coefficients")
    g = f", g = {c.gravity:g} m/s$^2$" if c.bearing_model == "frb" else ""
    ax.set_title(f"Campbell diagram: {c.title or 'rotor'}\n{what}{g}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    if bx is not None:
        bx.axhline(0.0, color="k", lw=0.8)
        ld = c.log_dec[np.isfinite(c.log_dec)]
        if ld.size:
            lo = min(float(ld.min()), 0.0)
            hi = min(float(ld.max()), 3.0)
            bx.set_ylim(lo - 0.1 * (hi - lo) - 0.05, hi + 0.1 * (hi - lo) + 0.05)
        bx.set_ylabel("log decrement [-]")
        bx.set_xlabel(xlabel)
        bx.grid(alpha=0.3)
    else:
        ax.set_xlabel(xlabel)
    return fig


def mode_shapes_figure(c, speed: float, n_modes: int = 4, speed_unit: str = "rpm"):
    """Mode shapes of the first ``n_modes`` tracked modes at the grid speed nearest ``speed``
    [rad/s]: the whirl component of the mode's sense along the shaft, ``w = x + i y`` (forward)
    or ``x - i y`` (backward) per node, scaled by its largest node value (so 1 there, and a
    sign change is a node of the shape): real part solid, imaginary part (the part out of phase,
    from damping) dashed; the bearing stations as dotted lines and, for floating ring bearings,
    the ring's whirl in the same scale as a triangle at its station."""
    i = c.index_of_speed(speed)
    n = min(int(n_modes), c.n_modes)
    if n < 1:
        raise ValueError(f"number of mode shapes must be >= 1, got {n_modes!r}")
    ncol = 2 if n > 1 else 1
    nrow = math.ceil(n / ncol)
    fig = _figure((4.0 * ncol, 2.6 * nrow + 0.6))
    axes = np.atleast_1d(fig.subplots(nrow, ncol, sharex=True, squeeze=False).ravel())
    z = c.node_z * 1e3
    for k in range(n):
        a = axes[k]
        col = _colour(k)
        sh = c.shapes[i, k]
        if not np.all(np.isfinite(sh)):
            a.text(0.5, 0.5, "no mode tracked here", ha="center", transform=a.transAxes)
            continue
        sense = 1j if c.forward[i, k] else -1j
        w = sh[:, 0] + sense * sh[:, 1]
        ref = w[int(np.argmax(np.abs(w)))]
        a.plot(z, (w / ref).real, "-o", color=col, ms=3, label="whirl, in phase")
        a.plot(z, (w / ref).imag, "--", color=col, lw=1.0, label="out of phase")
        a.axhline(0.0, color="k", lw=0.6)
        for name, zs in c.stations.items():
            a.axvline(zs * 1e3, color="0.4", ls=":", lw=1.0)
        rs = c.ring_shapes[i, k]
        zs = np.array(list(c.stations.values())) * 1e3
        if np.all(np.isfinite(rs)):
            a.plot(zs, ((rs[:, 0] + sense * rs[:, 1]) / ref).real, "^", color="k", ms=6, label="ring")
        whirl = "forward" if c.forward[i, k] else "backward"
        a.set_title(f"mode {k + 1}: {c.frequency_hz[i, k]:.0f} Hz, {whirl}, log dec {c.log_dec[i, k]:.2f}",
                    fontsize=9)
        a.set_ylabel("whirl amplitude [-]")
        a.grid(alpha=0.3)
        if k == 0:
            a.legend(fontsize=7)
    for a in axes[n:]:
        a.set_visible(False)
    for a in axes[max(0, n - ncol):n]:
        a.set_xlabel("axial position z [mm]")
    fig.suptitle(f"mode shapes at {_fmt_speed(c.speeds[i], speed_unit)} ({c.title or 'rotor'}; "
                 "dotted: bearing stations)", fontsize=10)
    return fig


def stability_map_figure(smap, speed_unit: str = "rpm", n_modes: int | None = None):
    """Log decrement ([Bin] Fig. 4) and damped natural frequency [Hz] ([Bin] Fig. 5) of the
    tracked modes of a :class:`~orchestrator.analysis.stability_map.StabilityMap` against shaft
    speed, one colour per physical mode, the threshold of instability as a red line."""
    fac, xlabel = _speed_unit(speed_unit)
    ld = smap.log_dec(n_modes, tracked=True)
    fq = smap.frequency_hz(n_modes, tracked=True)
    x = smap.speeds * fac
    fig = _figure((7.5, 7.5))
    a1, a2 = fig.subplots(2, 1, sharex=True)
    for k in range(ld.shape[1]):
        col = _colour(k)
        a1.plot(x, ld[:, k], "-o", color=col, ms=3, lw=1.2, label=f"mode {k + 1}")
        a2.plot(x, fq[:, k], "-o", color=col, ms=3, lw=1.2)
    a1.axhline(0.0, color="k", lw=0.8)
    finite = ld[np.isfinite(ld)]
    if finite.size:
        lo = min(float(finite.min()), 0.0)
        hi = min(float(finite.max()), 3.0)       # strongly damped modes are clipped
        a1.set_ylim(lo - 0.1 * (hi - lo) - 0.05, hi + 0.1 * (hi - lo) + 0.05)
    a2.plot(x, smap.speeds / (2 * math.pi), "--", color="0.35", lw=0.9, label="1x")
    a2.plot(x, 0.5 * smap.speeds / (2 * math.pi), ":", color="0.35", lw=0.9, label="0.5x")
    if smap.threshold is not None:
        t = smap.threshold * fac
        lab = ("unstable from the lowest speed" if smap.unstable_from_start
               else f"threshold {_fmt_speed(smap.threshold, speed_unit)}")
        for a in (a1, a2):
            a.axvline(t, color="r", lw=1.0, ls="--", label=lab if a is a1 else None)
    a1.set_ylabel("logarithmic decrement [-]")
    a1.set_title((smap.title or "stability map") + f"  (g = {smap.gravity:g} m/s$^2$; "
                 "modes tracked by MAC)", fontsize=10)
    a1.legend(fontsize=8, ncol=2)
    a1.grid(alpha=0.3)
    a2.set_xlabel(xlabel)
    a2.set_ylabel("damped natural frequency [Hz]")
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    return fig


__all__ = ["campbell_figure", "mode_shapes_figure", "stability_map_figure"]
