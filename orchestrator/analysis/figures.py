"""Every figure of a run-up, as a :class:`matplotlib.figure.Figure` (no pyplot, the process's
backend is never touched; callers save or show them).  Units: :mod:`.units` (docs/plots.md).

* :func:`waterfall` -- cascade of short-time amplitude spectra (lines per speed slice, 3-D) and
  its top view with the order lines 1x, 0.5x, 0.5 (omega_J + omega_R) and 0.5 omega_R of every
  floating ring ([Schweizer] Fig. 7 b, c); the trend of each window removed (spectra.detrend);
* :func:`bode` -- 1x amplitude and phase lag against shaft speed: per window, the Hann-weighted
  Fourier coefficient of the detrended signal at the recorded rotor angle phi,
  c = 2 sum(w x e^{-i phi}) / sum(w), x ~ |c| cos(phi - lag);
* :func:`amplitudes` -- overall (sqrt(2) RMS), 1x and sub-synchronous amplitude against speed;
* :func:`orbits` -- journal orbits relative to the housing in short windows at chosen speeds,
  small multiples (rows: bearings, columns: speeds), with the clearance circle;
* :func:`eccentricities`, :func:`ring_speed_ratio`, :func:`omega_eff` -- film and ring channels
  against speed, classified ranges shaded;
* :func:`force_spectra` -- top views of the bearing forces ([RotorNoise] Fig. 5);
* :func:`campbell` -- Campbell diagram with the measured sub-synchronous tracks.

Each takes the :class:`~orchestrator.analysis.run_data.RunData` of a run (``load_run``) and,
where it shades or marks classified ranges, the analysis result (``run_analysis``).
"""
from __future__ import annotations

import math
import textwrap

import numpy as np
from matplotlib.figure import Figure

from orchestrator.analysis import units as U
from orchestrator.analysis.spectra import amplitude_spectrogram, auto_window, detrend, make_windows, segments, uniform

#: colours and markers of the classified kinds (the marker keeps a kind readable in grey print)
KIND_STYLE = {"synchronous": ("0.85", "o"), "Sub1": ("tab:orange", "o"), "Sub2": ("tab:green", "s"),
              "Sub3": ("tab:purple", "D"), "TotalInstability": ("tab:red", "^")}
KIND_COLORS = {k: c for k, (c, _) in KIND_STYLE.items()}
#: perceptual colour maps (no jet): spectra, force spectra
SPECTRUM_CMAP = "viridis"
FORCE_CMAP = "magma"
#: order lines of the top view: name -> (style, colour)
ORDER_STYLE = {"1x": ("--", "tab:red"), "0.5x": (":", "tab:orange"),
               "0.5 (omega_J + omega_R)": ("-.", "tab:cyan"), "0.5 omega_R": ((0, (1, 2)), "w")}
SUB_BAND = (0.03, 0.92)           # sub-synchronous band, fraction of the shaft speed (options.band)
DYN_RANGE_DB = 60.0               # top view: colour range below the largest amplitude
LEGEND = dict(fontsize=7, framealpha=0.9, facecolor="white", edgecolor="0.6", labelcolor="black")


def new_figure(width, height) -> Figure:
    """A Figure with constrained layout (titles and labels are never cut at the edges)."""
    return Figure(figsize=(width, height), layout="constrained")


def _legend(ax, **kw):
    opts = dict(LEGEND)
    opts.update(kw)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**opts)


# ------------------------------------------------------------------------------------ helpers

def pool_columns(freqs, amp, n_max=900):
    """At most n_max frequency columns for display: the maximum over groups of adjacent bins (a
    peak keeps its height; only where it is drawn coarsens)."""
    n = freqs.size
    if n <= n_max:
        return freqs, amp
    p = int(math.ceil(n / n_max))
    m = (n // p) * p
    f = freqs[:m].reshape(-1, p).mean(axis=1)
    a = amp[:, :m].reshape(amp.shape[0], -1, p).max(axis=2)
    return f, a


def decimate(x, y, n=3000):
    """At most ~2n points of (x, y) keeping each bucket's minimum and maximum of y (the envelope
    of a fast oscillation survives)."""
    m = len(y)
    if m <= 2 * n:
        return x, y
    k = m // n
    yy = y[: k * n].reshape(n, k)
    xx = x[: k * n].reshape(n, k)
    i_min, i_max = yy.argmin(axis=1), yy.argmax(axis=1)
    first = np.minimum(i_min, i_max)
    second = np.maximum(i_min, i_max)
    rows = np.arange(n)
    xo = np.column_stack([xx[rows, first], xx[rows, second]]).ravel()
    yo = np.column_stack([yy[rows, first], yy[rows, second]]).ravel()
    return xo, yo


def _shade(ax, result, x_of_time):
    """Shade the classified sub-synchronous ranges on an axis whose x is x_of_time(t)."""
    if not result:
        return
    done = set()
    for r in result.get("ranges", []):
        if r["kind"] == "synchronous":
            continue
        lab = r["kind"] if r["kind"] not in done else None
        done.add(r["kind"])
        ax.axvspan(x_of_time(r["onset_time_s"]), x_of_time(r["end_time_s"]), color=KIND_COLORS[r["kind"]],
                   alpha=0.15, lw=0, label=lab)


def _span(v):
    """(low, high) of an axis over the values v; a band around a constant value (a run at constant
    speed) instead of a singular range."""
    lo, hi = float(np.min(v)), float(np.max(v))
    if hi <= lo:
        pad = max(0.05 * abs(hi), 1.0)
        lo, hi = lo - pad, hi + pad
    return lo, hi


def _speed_axis(run, speed_unit):
    sp = U.speed_from_rad_s(run.omega, speed_unit)
    return sp, (lambda tt: float(np.interp(tt, run.t, sp)))


def _grid(fig, n, ncols_max=2):
    ncol = min(ncols_max, n)
    nrow = int(math.ceil(n / ncol))
    axes = fig.subplots(nrow, ncol, squeeze=False)
    flat = [ax for row in axes for ax in row]
    for ax in flat[n:]:
        ax.set_visible(False)
    return flat[:n]


def floating_rings(run):
    """Bearings whose ring turns, with a recorded ring speed."""
    return [b for b in run.bearings if not b.fixed and b.ring_omega is not None]


# ------------------------------------------------------------------------------------ waterfall

def order_lines(run, t_c, sp_hz):
    """Order lines of the top view at the window centres t_c: name -> frequency [Hz] per window.
    1x and 0.5x of the shaft; 0.5 (omega_J + omega_R) (inner-film whirl) and 0.5 omega_R (outer-film
    whirl) of each floating ring, ring speed from the results ([Schweizer] sec. 3)."""
    lines = {"1x": sp_hz, "0.5x": 0.5 * sp_hz}
    rings = floating_rings(run) if run is not None else []
    for b in rings:
        f_r = np.interp(t_c, run.t, b.ring_omega) / (2 * math.pi)
        tag = f" {b.name}" if len(rings) > 1 else ""
        lines["0.5 (omega_J + omega_R)" + tag] = 0.5 * (sp_hz + f_r)
        lines["0.5 omega_R" + tag] = 0.5 * f_r
    return lines


def _order_style(name):
    for k, v in ORDER_STYLE.items():
        if name == k or name.startswith(k + " "):
            return v
    return "--", "w"


def waterfall(run, signal=None, *, channel=None, speed_unit=U.DEFAULT_SPEED_UNIT, title=None, label=None,
              scale=U.UM_PER_M, unit=U.DISPLACEMENT_UNIT, window_s=None, tracks=None, n_lines=40, fmax=None,
              max_windows=400) -> Figure | None:
    """Cascade (3-D, one amplitude spectrum per speed slice) and top view (amplitude in dB against
    frequency and shaft speed, order lines) of a channel of ``run``: ``channel`` names a recorded
    channel, or ``signal`` gives the samples (e.g. a bearing's complex whirl x + i y: two-sided
    spectrum, negative frequencies backward whirl).  ``tracks``: (kind, shaft speed [Hz],
    frequency [Hz]) points drawn on the top view.  None if the record is shorter than a window."""
    if signal is None:
        if channel is None:
            raise ValueError("waterfall needs a channel name or a signal")
        if channel not in run.channels:
            raise KeyError(f"channel {channel} was not recorded (channels: {', '.join(sorted(run.channels))})")
        signal = run.results[channel]
    name = channel or "signal"
    label = label or name.rsplit(".", 1)[-1]
    sg = amplitude_spectrogram(run.t, signal, run.speed_hz, window_s, max_windows=max_windows)
    if sg is None:
        return None
    t_c, sp_hz, freqs, amp = sg
    amp = amp * scale
    sp = U.speed_from_hz(sp_hz, speed_unit)
    top_hz = float(np.max(sp_hz)) if sp_hz.size else 1.0
    two_sided = bool(freqs.min() < 0)
    fmax = fmax or 1.1 * max(top_hz, 1.0)
    fmax = min(fmax, float(np.max(np.abs(freqs))))
    fmin = -fmax if two_sided else 0.0
    sel = (freqs >= fmin) & (freqs <= fmax)
    fs, a = pool_columns(freqs[sel], amp[:, sel])
    lines = order_lines(run, t_c, sp_hz)

    fig = new_figure(13.5, 5.6)
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    rows = np.linspace(0, len(sp) - 1, min(n_lines, len(sp))).round().astype(int)
    from matplotlib.collections import PolyCollection
    from matplotlib.ticker import MaxNLocator

    # one spectrum per slice, drawn as a white-filled outline: the slices in front hide what lies
    # behind them (the collection sorts its polygons by depth)
    polys = [np.column_stack([np.r_[fs[0], fs, fs[-1]], np.r_[0.0, a[k], 0.0]]) for k in rows]
    ax3.add_collection3d(PolyCollection(polys, facecolors="white", edgecolors="tab:blue", linewidths=0.6),
                         zs=sp[rows], zdir="y")
    ax3.xaxis.set_major_locator(MaxNLocator(5))
    ax3.yaxis.set_major_locator(MaxNLocator(5))
    for nm, f_line in lines.items():
        style, color = _order_style(nm)
        ok = np.abs(f_line) <= fmax
        ax3.plot(f_line[ok], sp[ok], np.zeros(int(ok.sum())), linestyle=style,
                 color="k" if color == "w" else color, lw=0.9)
    ax3.set_xlabel(U.FREQUENCY_LABEL)
    ax3.set_ylabel(U.speed_label(speed_unit))
    ax3.set_zlabel(f"{label} [{unit}]")
    ax3.set_xlim(fmin, fmax)
    ylim = _span(sp)
    ax3.set_ylim(*ylim)
    ax3.set_zlim(0, float(a.max()) * 1.05 if a.max() > 0 else 1.0)
    ax3.view_init(elev=32, azim=-62)
    ax3.set_title("cascade")

    ax = fig.add_subplot(1, 2, 2)
    ref = float(a.max()) if a.max() > 0 else 1.0
    db = 20 * np.log10(np.maximum(a, ref * 10 ** (-DYN_RANGE_DB / 20)) / ref)
    mesh = ax.pcolormesh(fs, sp, db, shading="nearest", cmap=SPECTRUM_CMAP, vmin=-DYN_RANGE_DB, vmax=0.0,
                         rasterized=True)
    fig.colorbar(mesh, ax=ax, label=f"{label} re {ref:.3g} {unit} [dB]")
    for nm, f_line in lines.items():
        style, color = _order_style(nm)
        ax.plot(f_line, sp, linestyle=style, color=color, lw=1.0, label=nm)
        if two_sided and nm == "1x":
            ax.plot(-f_line, sp, linestyle=style, color=color, lw=0.6)
    if two_sided:
        ax.axvline(0.0, color="0.7", lw=0.4)
    if tracks:
        for kind in [k for k in KIND_STYLE if k in {q[0] for q in tracks}]:
            pts = np.array([(f, w) for k, w, f in tracks if k == kind])
            color, marker = KIND_STYLE[kind]
            ax.plot(pts[:, 0], U.speed_from_hz(pts[:, 1], speed_unit), marker, ms=4.0, mfc="none", mec=color,
                    mew=0.9, ls="none", label=f"classified {kind}")     # open: the ridge stays visible
    ax.set_xlim(fmin, fmax)
    ax.set_ylim(*ylim)
    ax.set_xlabel(U.FREQUENCY_LABEL + ("  (negative: backward whirl)" if two_sided else ""))
    ax.set_ylabel(U.speed_label(speed_unit))
    ax.set_title("top view")
    _legend(ax, loc="upper left")
    fig.suptitle(title or f"waterfall of {name}")
    return fig


# ------------------------------------------------------------------------------------ order tracking

def tracked(run, x, window_s=None, overlap=0.75, min_revolutions=4.0):
    """Per short-time window of ``x`` (real, or complex x + i y): centre time [s], shaft speed [Hz],
    1x coefficient c (real x ~ Re(c e^{i phi}); complex: forward 1x, z ~ c e^{i phi}), overall
    amplitude (real: sqrt(2) RMS; complex: RMS radius) and sub-synchronous amplitude (the spectral
    energy in SUB_BAND x shaft speed, Parseval), all of the detrended window.  Windows with fewer
    than ``min_revolutions`` shaft turns give NaN."""
    t = np.asarray(run.t, dtype=float)
    tu, (xu, su, pu), _ = uniform(t, np.asarray(x), run.speed_hz, run.phi)
    w = make_windows(tu, su, window_s or auto_window(tu, su), overlap)
    if w is None:
        return None
    seg = detrend(segments(w, xu))
    ph = segments(w, pu)
    hw = w.hann[None, :]
    real = not np.iscomplexobj(seg)
    c = (2.0 if real else 1.0) * (seg * hw * np.exp(-1j * ph)).sum(axis=1) / w.hann.sum()
    msq = (np.abs(seg) ** 2 * hw ** 2).sum(axis=1) / float(np.sum(w.hann ** 2))
    overall = np.sqrt((2.0 if real else 1.0) * msq)
    S = np.fft.fft(seg * hw, n=w.nfft, axis=1) / w.hann.sum()
    f = np.fft.fftfreq(w.nfft, w.dt)
    norm = w.nfft * float(np.sum(w.hann ** 2)) / float(w.hann.sum()) ** 2
    # the band stops 2 bins short of 0 and of the 1x line: the Hann main lobes of the trend
    # residue and of the 1x component (+-2 bins) stay out of it at low speeds
    lo = np.maximum(SUB_BAND[0] * w.f_shaft, 2.0 * w.df)[:, None]
    hi = np.minimum(SUB_BAND[1] * w.f_shaft, w.f_shaft - 2.0 * w.df)[:, None]
    band = (np.abs(f)[None, :] >= lo) & (np.abs(f)[None, :] <= hi)
    e = (np.abs(S) ** 2 * band).sum(axis=1) / norm
    sub = np.sqrt((2.0 if real else 1.0) * e)     # real: the positive and negative halves of one tone
    bad = w.f_shaft * w.T < min_revolutions
    for arr in (overall, sub):
        arr[bad] = np.nan
    c = np.where(bad, np.nan + 0j, c)
    return w.t_c, w.f_shaft, c, overall, sub


def _bode_channels(run, channels):
    if channels:
        out = []
        for ch in channels:
            if ch not in run.channels:
                raise KeyError(f"channel {ch} was not recorded (channels: {', '.join(sorted(run.channels))})")
            out.append((ch, run.results[ch]))
        return out
    out = []
    main = waterfall_channel(run)
    if main and main in run.channels:
        out.append((main, run.results[main]))
    for b in run.bearings:
        out.append((f"{b.name} journal y (rel. housing)", b.z.imag))
    return out


def bode(run, channels=None, *, speed_unit=U.DEFAULT_SPEED_UNIT, window_s=None, result=None) -> Figure | None:
    """1x amplitude [um] and phase lag [deg] against shaft speed of ``channels`` (default: the first
    probe's y and each bearing's journal y relative to the housing), from :func:`tracked`."""
    items = _bode_channels(run, channels)
    if not items:
        return None
    fig = new_figure(8.0, 6.2)
    ax_a, ax_p = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    _, x_of_t = _speed_axis(run, speed_unit)
    drawn = 0
    for k, (name, x) in enumerate(items):
        tr = tracked(run, x, window_s)
        if tr is None:
            continue
        _, f_sh, c, _, _ = tr
        sp = U.speed_from_hz(f_sh, speed_unit)
        lag = np.degrees(np.mod(-np.angle(c), 2 * np.pi))
        color = f"C{k}"
        ax_a.plot(sp, U.UM_PER_M * np.abs(c), color=color, lw=1.0, label=name)
        ax_p.plot(sp, lag, ".", ms=2.0, color=color)
        drawn += 1
    if not drawn:
        return None
    _shade(ax_a, result, x_of_t)
    ax_a.set_ylabel(U.displacement_label("1x amplitude"))
    ax_a.set_ylim(bottom=0)
    ax_a.grid(True, lw=0.3)
    _legend(ax_a, loc="upper left")
    ax_p.set_ylabel(U.PHASE_LAG_LABEL)
    ax_p.set_ylim(0, 360)
    ax_p.set_yticks(range(0, 361, 90))
    ax_p.grid(True, lw=0.3)
    ax_p.set_xlabel(U.speed_label(speed_unit))
    fig.suptitle("Bode plot: synchronous (1x) response, phase at the recorded rotor angle")
    return fig


def amplitudes(run, *, speed_unit=U.DEFAULT_SPEED_UNIT, window_s=None, result=None) -> Figure | None:
    """Per bearing, overall, 1x (forward) and sub-synchronous whirl amplitude of the journal relative
    to the housing against shaft speed (:func:`tracked` of x + i y)."""
    if not run.bearings:
        return None
    fig = new_figure(8.0 * min(2, len(run.bearings)), 4.0 * math.ceil(len(run.bearings) / 2))
    axes = _grid(fig, len(run.bearings))
    _, x_of_t = _speed_axis(run, speed_unit)
    for ax, b in zip(axes, run.bearings):
        tr = tracked(run, b.z, window_s)
        if tr is None:
            ax.set_visible(False)
            continue
        _, f_sh, c, overall, sub = tr
        sp = U.speed_from_hz(f_sh, speed_unit)
        ax.plot(sp, U.UM_PER_M * overall, "-", color="0.55", lw=2.6, label="overall (RMS radius)")
        ax.plot(sp, U.UM_PER_M * np.abs(c), "-", color="tab:blue", lw=1.0, label="1x forward")
        ax.plot(sp, U.UM_PER_M * sub, "-", color="tab:orange", lw=1.0,
                label=f"sub-synchronous ({SUB_BAND[0]:g}-{SUB_BAND[1]:g} x shaft speed)")
        _shade(ax, result, x_of_t)
        ax.set_ylim(bottom=0)
        ax.set_xlabel(U.speed_label(speed_unit))
        ax.set_ylabel(U.displacement_label("whirl amplitude"))
        ax.set_title(f"{b.name}: journal relative to housing")
        ax.grid(True, lw=0.3)
        _legend(ax, loc="best")
    fig.suptitle("total and sub-synchronous amplitude against speed")
    return fig


# ------------------------------------------------------------------------------------ orbits

def default_orbit_speeds_hz(run, result=None, n=6) -> list[float]:
    """Shaft speeds [Hz] of the orbit windows: the middle of each classified range (at most n,
    the longest first), filled up with evenly spaced speeds over the run."""
    rs = sorted((result or {}).get("ranges", []), key=lambda r: r["onset_time_s"] - r["end_time_s"])
    picks = [float(np.interp(0.5 * (r["onset_time_s"] + r["end_time_s"]), run.t, run.speed_hz)) for r in rs[:n]]
    lo, hi = float(np.min(run.speed_hz)), float(np.max(run.speed_hz))
    if hi <= lo:
        return [hi]
    for s in np.linspace(lo, hi, n + 2)[1:-1]:
        if len(picks) >= n:
            break
        if all(abs(s - p) > 0.08 * (hi - lo) for p in picks):
            picks.append(float(s))
    return sorted(picks)


def time_at_speed(run, speed_hz) -> float:
    """First time the shaft reaches ``speed_hz`` (the closest one if it never does)."""
    sp = run.speed_hz
    above = np.nonzero(sp >= speed_hz)[0]
    i = int(above[0]) if above.size else int(np.argmin(np.abs(sp - speed_hz)))
    return float(run.t[i])


def _smooth_orbit(t, z, tc, half, f_hz, per_rev=48):
    """The samples of ``z`` within tc +- half, through a cubic spline at ``per_rev`` points per
    shaft revolution where the record has fewer (a 20 kHz record of a 3 kHz shaft has 7 points a
    turn: straight lines between them draw a polygon, not the orbit)."""
    sel = (t >= tc - half) & (t <= tc + half)
    zs, ts = z[sel], t[sel]
    if zs.size < 4 or f_hz * float(np.median(np.diff(ts))) * per_rev <= 1.0:
        return zs
    from scipy.interpolate import CubicSpline

    tt = np.linspace(ts[0], ts[-1], int(math.ceil((ts[-1] - ts[0]) * f_hz * per_rev)) + 1)
    return CubicSpline(ts, zs.real)(tt) + 1j * CubicSpline(ts, zs.imag)(tt)


def orbits(run, speeds_hz=None, *, times=None, speed_unit=U.DEFAULT_SPEED_UNIT, revolutions=10.0,
           min_window_s=1e-3, result=None) -> Figure | None:
    """Journal centre relative to the housing over ``revolutions`` shaft turns (at least
    ``min_window_s``) around each chosen shaft speed (or time): rows bearings, columns speeds, one
    scale per row, the clearance circle C_i + C_o (C_i for a fixed ring) dashed."""
    if not run.bearings:
        return None
    if times is None:
        speeds_hz = list(speeds_hz) if speeds_hz is not None else default_orbit_speeds_hz(run, result)
        times = [time_at_speed(run, s) for s in speeds_hz]
    if not times:
        return None
    nb, nt = len(run.bearings), len(times)
    # a fixed grid, not the constrained layout: its tick-box passes over many small axes cost
    # seconds, and the short titles and labels fit the margins below
    fig = Figure(figsize=(2.3 * nt + 0.8, 2.5 * nb + 0.7))
    fig.subplots_adjust(left=0.7 / (2.3 * nt + 0.8), right=0.99, bottom=0.45 / (2.5 * nb + 0.7),
                        top=1 - 0.5 / (2.5 * nb + 0.7), wspace=0.25, hspace=0.35)
    axes = fig.subplots(nb, nt, squeeze=False, sharex="row", sharey="row")
    th = np.linspace(0, 2 * np.pi, 200)
    from matplotlib.ticker import MaxNLocator

    for i, b in enumerate(run.bearings):
        c = (b.c_inner or 0.0) + (0.0 if b.fixed else (b.c_outer or 0.0))
        wins = []
        for tc in times:
            f = max(float(np.interp(tc, run.t, run.speed_hz)), 1e-9)
            half = 0.5 * max(revolutions / f, min_window_s)
            wins.append((f, _smooth_orbit(run.t, U.UM_PER_M * b.z, tc, half, f)))
        # one scale per row, fitted to its largest orbit (the clearance circle only where it fits)
        reach = max((float(np.max(np.abs(z))) for _, z in wins if z.size), default=1.0)
        lim = min(1.15 * reach, 1.05 * U.UM_PER_M * c) if c > 0 else 1.15 * reach
        lim = max(lim, 1e-3)
        for j, (f, z) in enumerate(wins):
            ax = axes[i][j]
            ax.plot(z.real, z.imag, lw=0.7, color="tab:blue")
            if z.size:
                ax.plot(z.real[-1:], z.imag[-1:], "o", ms=2.5, color="tab:red")
            if c > 0:
                ax.plot(U.UM_PER_M * c * np.cos(th), U.UM_PER_M * c * np.sin(th), "k--", lw=0.6)
            ax.set_xlim(-lim, lim)
            ax.set_ylim(-lim, lim)
            ax.set_aspect("equal", "box")
            ax.xaxis.set_major_locator(MaxNLocator(4, symmetric=True))
            ax.yaxis.set_major_locator(MaxNLocator(4, symmetric=True))
            ax.tick_params(labelsize=6)
            ax.grid(True, lw=0.3)
            ax.set_title(f"{U.format_speed(f, speed_unit)}", fontsize=8)
            if j == 0:
                cl = f", clearance {U.UM_PER_M * c:.0f} {U.DISPLACEMENT_UNIT}" if c > 0 else ""
                ax.set_ylabel(f"{b.name}{cl}\n" + U.displacement_label("y"), fontsize=7)
            if i == nb - 1:
                ax.set_xlabel(U.displacement_label("x"), fontsize=7)
    fig.suptitle(f"journal orbits relative to the housing, {revolutions:g} revolutions per window "
                 "(dashed: clearance circle where it fits the scale; dot: end of the window)", fontsize=9)
    return fig


# ------------------------------------------------------------------------------------ film channels

def eccentricities(run, *, speed_unit=U.DEFAULT_SPEED_UNIT, result=None) -> Figure | None:
    """Per bearing, inner and outer film eccentricity ratio against shaft speed."""
    bs = [b for b in run.bearings if f"{b.name}.inner.eps" in run.channels]
    if not bs:
        return None
    fig = new_figure(6.0 * min(2, len(bs)), 3.8 * math.ceil(len(bs) / 2))
    axes = _grid(fig, len(bs))
    sp, x_of_t = _speed_axis(run, speed_unit)
    for ax, b in zip(axes, bs):
        for film, color in (("inner", "tab:blue"), ("outer", "tab:orange")):
            key = f"{b.name}.{film}.eps"
            if key not in run.channels or (film == "outer" and b.fixed):
                continue
            ax.plot(*decimate(sp, run.results[key]), lw=0.6, color=color, label=f"{film} film")
        _shade(ax, result, x_of_t)
        ax.set_ylim(0, 1.02)
        ax.set_ylabel(U.ratio_label("eccentricity ratio"))
        ax.set_xlabel(U.speed_label(speed_unit))
        ax.set_title(b.name)
        ax.grid(True, lw=0.3)
        _legend(ax, loc="upper left")
    fig.suptitle("film eccentricities")
    return fig


def ring_speed_ratio(run, *, speed_unit=U.DEFAULT_SPEED_UNIT, result=None) -> Figure | None:
    """Ring speed / journal speed of each floating ring against shaft speed."""
    bs = [b for b in run.bearings if not b.fixed and f"{b.name}.ring.speed_ratio" in run.channels]
    if not bs:
        return None
    fig = new_figure(7.0, 4.2)
    ax = fig.subplots()
    sp, x_of_t = _speed_axis(run, speed_unit)
    for k, b in enumerate(bs):
        ax.plot(*decimate(sp, run.results[f"{b.name}.ring.speed_ratio"]), lw=0.8, color=f"C{k}", label=b.name)
    _shade(ax, result, x_of_t)
    ax.set_xlabel(U.speed_label(speed_unit))
    ax.set_ylabel(U.ratio_label("ring speed / journal speed"))
    ax.set_ylim(0, 1.0)
    ax.grid(True, lw=0.3)
    _legend(ax, loc="upper right")
    ax.set_title("ring speed ratios")
    return fig


def omega_eff(run, *, speed_unit=U.DEFAULT_SPEED_UNIT, result=None, clip=2.5) -> Figure | None:
    """Per bearing, the films' effective hydrodynamic angular velocities ([Schweizer] eq. A.9)
    divided by the shaft angular velocity: omega_J + omega_R - 2 d(delta)/dt (inner) and
    omega_R - 2 d(delta)/dt (outer).  A film whirls where it crosses zero; a ratio keeps one unit
    in the figure.  d(delta)/dt is singular where eps passes 0: clipped at +-``clip``."""
    bs = [b for b in run.bearings if f"{b.name}.inner.omega_eff" in run.channels]
    if not bs:
        return None
    fig = new_figure(6.0 * min(2, len(bs)), 3.8 * math.ceil(len(bs) / 2))
    axes = _grid(fig, len(bs))
    sp, x_of_t = _speed_axis(run, speed_unit)
    om = np.where(np.abs(run.omega) > 1e-9, run.omega, np.nan)
    for ax, b in zip(axes, bs):
        for film, color in (("inner", "tab:blue"), ("outer", "tab:orange")):
            key = f"{b.name}.{film}.omega_eff"
            if key not in run.channels or (film == "outer" and b.fixed):
                continue
            y = np.clip(run.results[key] / om, -clip, clip)
            ok = np.isfinite(y)
            ax.plot(*decimate(sp[ok], y[ok]), lw=0.5, color=color, label=f"{film} film")
        ax.axhline(0.0, color="k", lw=0.6)
        _shade(ax, result, x_of_t)
        ax.set_ylim(-clip, clip)
        ax.set_ylabel(U.ratio_label("omega_eff / omega_J") + f"\n(clipped at +-{clip:g})")
        ax.set_xlabel(U.speed_label(speed_unit))
        ax.set_title(b.name)
        ax.grid(True, lw=0.3)
        _legend(ax, loc="upper right")
    fig.suptitle("effective hydrodynamic angular velocity / shaft angular velocity: inner "
                 "(omega_J + omega_R - 2 d(delta)/dt), outer (omega_R - 2 d(delta)/dt)", fontsize=9)
    return fig


def force_spectra(run, *, speed_unit=U.DEFAULT_SPEED_UNIT, window_s=None) -> Figure | None:
    """Top views of the bearing force on the housing (``<b>.housing.Fx`` when recorded, else the
    film force on the journal ``<b>.journal.Fx``) of every bearing ([RotorNoise] Fig. 5)."""
    items = []
    for b in run.bearings:
        for key in (f"{b.name}.housing.Fx", f"{b.name}.journal.Fx"):
            if key in run.channels:
                items.append(key)
                break
    if not items:
        return None
    fig = new_figure(6.4 * min(2, len(items)), 4.6 * math.ceil(len(items) / 2))
    axes = _grid(fig, len(items))
    top_hz = float(np.max(run.speed_hz))
    for ax, key in zip(axes, items):
        sg = amplitude_spectrogram(run.t, run.results[key], run.speed_hz, window_s)
        if sg is None:
            ax.set_visible(False)
            continue
        t_c, sp_hz, freqs, amp = sg
        sel = freqs <= 2.2 * max(top_hz, 1.0)
        fs, a = pool_columns(freqs[sel], amp[:, sel])
        sp = U.speed_from_hz(sp_hz, speed_unit)
        ref = float(a.max()) if a.max() > 0 else 1.0
        db = 20 * np.log10(np.maximum(a, ref * 10 ** (-DYN_RANGE_DB / 20)) / ref)
        mesh = ax.pcolormesh(fs, sp, db, shading="nearest", cmap=FORCE_CMAP, vmin=-DYN_RANGE_DB, vmax=0,
                             rasterized=True)
        fig.colorbar(mesh, ax=ax, label=f"force amplitude re {ref:.3g} {U.FORCE_UNIT} [dB]")
        for m, st in ((1, "--"), (2, "-."), (0.5, ":")):
            ax.plot(m * sp_hz, sp, st, color="c", lw=0.8, label=f"{m:g}x")
        ax.set_xlim(0, float(fs[-1]))
        ax.set_ylim(*_span(sp))
        ax.set_xlabel(U.FREQUENCY_LABEL)
        ax.set_ylabel(U.speed_label(speed_unit))
        ax.set_title(key)
        _legend(ax, loc="upper left")
    fig.suptitle("bearing force spectra")
    return fig


# ------------------------------------------------------------------------------------ Campbell

def rotor_definition(run):
    """The rotor definition of the run: components.<rotor>.parameters.rotor_file (an absolute
    path in the metadata; "" = the default turbocharger rotor)."""
    from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE, load_rotor_file

    rotor = run.speed_channel.split(".")[0]
    comps = (run.info.get("metadata", {}) or {}).get("components", {}) or {}
    path = (comps.get(rotor, {}).get("parameters", {}) or {}).get("rotor_file") or DEFAULT_ROTOR_FILE
    return load_rotor_file(path), path


def measured_tracks(classified, result=None):
    """(kind, shaft speed [Hz], frequency [Hz]) of every sub-synchronous detection above threshold;
    with ``result``, only those inside a classified range of their kind."""
    if classified is None:
        return []
    w = classified.windows
    spans = None
    if result is not None:
        spans = [(r["kind"], r["onset_time_s"], r["end_time_s"]) for r in result.get("ranges", [])]
    out = []
    for k, dets in enumerate(classified.detections):
        for d in dets:
            if not d.strong:
                continue
            if spans is not None and not any(kd == d.kind and a <= w.t_c[k] <= b for kd, a, b in spans):
                continue
            out.append((d.kind, float(w.f_shaft[k]), d.f))
    return out


def _frb_campbell(run, top_hz, n_speeds, n_modes, speed_unit, classified, result):
    """The run's system (its system file text, paths relative to its rotor file's folder) with the
    floating ring bearings linearized at n_speeds speeds up to the run's top speed."""
    from pathlib import Path

    from orchestrator.cosim.system_file import load_system_text

    from .campbell import system_campbell
    from .campbell_plots import campbell_figure

    _, rotor_path = rotor_definition(run)
    system = load_system_text(run.info.get("system_file") or "", base_dir=Path(rotor_path).parent)
    c = system_campbell(system, "frb", max_speed=2 * math.pi * top_hz, points=max(int(n_speeds), 2),
                        n_modes=n_modes)
    measured = []
    tracks = measured_tracks(classified, result)
    for kind in ("Sub1", "Sub2", "Sub3", "TotalInstability"):
        pts = np.array([(w, fr) for k, w, fr in tracks if k == kind])
        if pts.size:
            measured.append((kind, 2 * math.pi * pts[:, 0], pts[:, 1]))
    return campbell_figure(c, speed_unit=speed_unit, measured=measured, max_frequency_hz=1.1 * top_hz)


def campbell(run, *, classified=None, result=None, speed_unit=U.DEFAULT_SPEED_UNIT, n_modes=8,
             n_speeds=13, bearings="frb") -> Figure | None:
    """Campbell diagram up to the top speed of the run with the measured sub-synchronous tracks by
    kind. ``bearings = "frb"`` (default): the run's system with its floating ring bearings
    linearized at each speed (orchestrator.analysis.campbell.system_campbell, as ``frb-cosim
    campbell SYSTEM_FILE``), critical speeds marked; if the run's system cannot be rebuilt, or
    ``bearings = "linear"``: fmu_rotor.campbell.campbell_data on the rotor file of the run with
    that file's linear bearing coefficients (forward modes filled, backward open), 1x and 0.5x."""
    from fmu_rotor.campbell import campbell_data

    top_hz = float(np.max(run.speed_hz))
    if top_hz <= 0:
        return None
    if bearings == "frb":
        try:
            return _frb_campbell(run, top_hz, n_speeds, n_modes, speed_unit, classified, result)
        except Exception:  # noqa: BLE001 - fall back to the rotor file's bearings, said in the title
            pass
    fig = new_figure(7.5, 5.4)
    ax = fig.subplots()
    note = ""
    try:
        definition, path = rotor_definition(run)
        data = campbell_data(definition, np.linspace(0.0, 2 * math.pi * top_hz, n_speeds), n_modes)
        s = U.speed_from_rad_s(data.speeds_rad_s, speed_unit)
        f = data.frequency_hz
        fwd = np.array([[len(wh) > k and wh[k] == "forward" for k in range(f.shape[1])] for wh in data.whirl])
        S = np.repeat(s[:, None], f.shape[1], axis=1)
        ax.plot(S[fwd], f[fwd], "o", ms=3, color="C3", label="forward mode (rotor file bearings)")
        ax.plot(S[~fwd], f[~fwd], "s", ms=3, mfc="none", color="C0", label="backward mode")
        from pathlib import Path

        note = Path(path).name
        stiff = [b for b in list(definition.bearings) + list(getattr(definition, "supports", ()))
                 if any(v for row in b.k_matrix() for v in row)]
        if not stiff:
            note += ": no linear bearing/support stiffness in the rotor file, free-free modes only"
        shown = np.isfinite(f) & (f <= 1.1 * top_hz)
        if not shown.any():
            lowest = np.nanmin(f) if np.isfinite(f).any() else float("nan")
            note += f"; lowest mode {lowest:.0f} Hz, above the plotted range"
    except Exception as exc:  # noqa: BLE001 - the measured tracks are still worth drawing
        note = f"no Campbell data: {type(exc).__name__}: {exc}"
    sp_hz = np.linspace(0, top_hz, 50)
    sp = U.speed_from_hz(sp_hz, speed_unit)
    ax.plot(sp, sp_hz, "k:", lw=1.0, label="1x")
    ax.plot(sp, 0.5 * sp_hz, "k-.", lw=0.7, label="0.5x")
    tracks = measured_tracks(classified, result)
    for kind in ("Sub1", "Sub2", "Sub3", "TotalInstability"):
        pts = np.array([(w, fr) for k, w, fr in tracks if k == kind])
        if pts.size:
            color, marker = KIND_STYLE[kind]
            ax.plot(U.speed_from_hz(pts[:, 0], speed_unit), pts[:, 1], marker, ms=4, mfc=color, mec="k", mew=0.3,
                    ls="none", label=f"measured {kind}")
    ax.set_xlim(0, float(sp[-1]))
    ax.set_ylim(0, 1.1 * top_hz)
    ax.set_xlabel(U.speed_label(speed_unit))
    ax.set_ylabel(U.FREQUENCY_LABEL)
    ax.set_title("Campbell diagram with measured sub-synchronous tracks\n" + "\n".join(textwrap.wrap(note, 90)),
                 fontsize=8)
    ax.grid(True, alpha=0.3)
    _legend(ax, loc="upper left")
    return fig


# ------------------------------------------------------------------------------------ channels

def waterfall_channel(run):
    """Default channel of the main waterfall: the first probe's y displacement ([Schweizer] Fig. 7
    shows the vertical vibration of the measurement point), else the first bearing station's y."""
    rotor = run.speed_channel.split(".")[0]
    stations = {f"{b.rotor}.{b.station}" for b in run.bearings}
    probes = sorted(n[:-2] for n in run.channels if n.startswith(rotor + ".") and n.endswith(".y")
                    and n[:-2] not in stations and f"{n[:-2]}.x" in run.channels)
    if probes:
        return probes[0] + ".y"
    if run.bearings:
        b = run.bearings[0]
        return f"{b.rotor}.{b.station}.y"
    return None
