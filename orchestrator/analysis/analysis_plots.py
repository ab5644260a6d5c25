"""The plots of ``frb-cosim analyze --plots`` and the report (matplotlib Agg; each written as PNG and PDF).

* :func:`plot_waterfall` (spectra of :func:`.spectra.amplitude_spectrogram`): spectrum cascade of any channel against shaft
  speed, as a 3-D waterfall and a top view side by side ([Schweizer] Fig. 7 b, c), with the 1x and
  0.5x order lines and, optionally, the classified sub-synchronous peaks;
* eccentricities of all films, ring speed ratios, effective angular velocities (inner/outer
  ``omega_eff``, [Schweizer] App. A eq. A.9) against shaft speed, with the classified ranges shaded;
* orbits of the journal relative to the housing in short windows around chosen times;
* bearing force spectra ([RotorNoise] Fig. 5: force amplitude over frequency and rotor speed);
* the Campbell diagram of the rotor (fmu_rotor.campbell.campbell_data on the rotor file of the
  run, with that file's linear bearing coefficients) with the measured sub-synchronous tracks.

:func:`analysis_plots` writes them all for a results directory (default RESULTS_DIR/analysis/).
Plots whose channels were not recorded are skipped.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from orchestrator.analysis.spectra import amplitude_spectrogram as spectrogram

KIND_COLORS = {"synchronous": "0.85", "Sub1": "tab:orange", "Sub2": "tab:green", "Sub3": "tab:purple",
               "TotalInstability": "tab:red"}
FORMATS = ("png", "pdf")


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, stem: Path, formats=FORMATS) -> list[Path]:
    """Write ``fig`` as stem.png, stem.pdf (dpi 110) and close it."""
    plt = _mpl()
    out = []
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    for ext in formats:
        p = stem.parent / f"{stem.name}.{ext}"        # channel names contain dots
        fig.savefig(p, dpi=110)
        out.append(p)
    plt.close(fig)
    return out


# ------------------------------------------------------------------------------------ spectra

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


def plot_waterfall(t, x, speed_hz, stem, *, title="", label="amplitude", scale=1e6, unit="um",
                   window_s=None, tracks=None, n_lines=40, formats=FORMATS, fmax=None) -> list[Path]:
    """3-D waterfall and top view of ``x`` against shaft speed, 1x and 0.5x order lines.

    ``tracks``: optional list of (kind, shaft speed [Hz], frequency [Hz]) points drawn on the top
    view.  ``scale``/``unit``: display scaling of the amplitude (default m -> um)."""
    sg = spectrogram(t, x, speed_hz, window_s)
    if sg is None:
        return []
    plt = _mpl()
    _, sp, freqs, amp = sg
    amp = amp * scale
    top = float(np.max(sp)) if sp.size else 1.0
    fmax = fmax or min(float(np.max(np.abs(freqs))), 1.25 * max(top, 1.0))
    two_sided = freqs.min() < 0
    fmin = -fmax if two_sided else 0.0
    sel = (freqs >= fmin) & (freqs <= fmax)
    fig = plt.figure(figsize=(13, 5.2))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    rows = np.linspace(0, len(sp) - 1, min(n_lines, len(sp))).round().astype(int)
    fs, amp_s = pool_columns(freqs[sel], amp[:, sel])
    for k in rows:
        ax3.plot(fs, np.full(fs.size, sp[k]), amp_s[k], lw=0.5, color="tab:blue", rasterized=True)
    for m, style, color in ((1.0, "--", "tab:red"), (0.5, ":", "tab:orange")):
        s_end = min(top, fmax / m)          # order line up to the frequency limit
        ax3.plot([0, m * s_end], [0, s_end], [0, 0], style, color=color, lw=0.9)
    ax3.set_xlabel("frequency [Hz]")
    ax3.set_ylabel("shaft speed [Hz]")
    ax3.set_zlabel(f"{label} [{unit}]")
    ax3.set_xlim(fmin, fmax)
    ax3.view_init(elev=35, azim=-60)
    ax = fig.add_subplot(1, 2, 2)
    a = amp_s
    floor = max(float(a.max()) * 1e-4, 1e-30)
    mesh = ax.pcolormesh(fs, sp, np.log10(np.maximum(a, floor)), shading="auto", cmap="viridis",
                         rasterized=True)
    fig.colorbar(mesh, ax=ax, label=f"log10 {label} [{unit}]")
    s = np.linspace(0, top, 50)
    ax.plot(s, s, "--", color="tab:red", lw=0.9, label="1x")
    ax.plot(0.5 * s, s, ":", color="tab:orange", lw=1.2, label="0.5x")
    if two_sided:
        ax.plot(-s, s, "--", color="tab:red", lw=0.5)
        ax.axvline(0.0, color="w", lw=0.4)
    if tracks:
        for kind in sorted({k for k, _, _ in tracks}):
            pts = np.array([(f, w) for k, w, f in tracks if k == kind])
            ax.plot(pts[:, 0], pts[:, 1], ".", ms=2.5, color=KIND_COLORS.get(kind, "w"), label=kind)
    ax.set_xlim(fmin, fmax)
    ax.set_ylim(float(np.min(sp)), top)
    ax.set_xlabel("frequency [Hz]" + ("  (negative: backward whirl)" if two_sided else ""))
    ax.set_ylabel("shaft speed [Hz]")
    ax.legend(loc="lower right", fontsize=7)
    ax.set_title("top view")
    fig.suptitle(title)
    fig.tight_layout()
    return save(fig, stem, formats)


# ------------------------------------------------------------------------------- time series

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


def _bearing_grid(nb, plt, ncols_max=2, size=(6.0, 3.6)):
    ncol = min(ncols_max, nb)
    nrow = int(math.ceil(nb / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(size[0] * ncol, size[1] * nrow), squeeze=False)
    return fig, [ax for row in axes for ax in row]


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


def plot_film_channels(run, stem, quantity, *, result=None, formats=FORMATS) -> list[Path]:
    """Per bearing, inner and outer film ``quantity`` ("eps" or "omega_eff") against shaft speed."""
    plt = _mpl()
    bs = [b for b in run.bearings if f"{b.name}.inner.{quantity}" in run.channels]
    if not bs:
        return []
    r = run.results
    fig, axes = _bearing_grid(len(bs), plt)
    sp = run.speed_hz
    x_of_t = lambda tt: float(np.interp(tt, run.t, sp))  # noqa: E731
    for ax, b in zip(axes, bs):
        for film, color in (("inner", "tab:blue"), ("outer", "tab:orange")):
            key = f"{b.name}.{film}.{quantity}"
            if key not in run.channels or (film == "outer" and b.fixed):
                continue
            y = r[key] / (2 * math.pi) if quantity == "omega_eff" else r[key]
            ax.plot(*decimate(sp, y), lw=0.5, color=color, label=f"{film} film")
        _shade(ax, result, x_of_t)
        if quantity == "eps":
            ax.set_ylim(0, 1.02)
            ax.set_ylabel("eccentricity ratio [-]")
        else:
            ax.axhline(0.0, color="k", lw=0.6)
            ax.plot(sp, sp, ":", color="0.5", lw=0.8, label="shaft speed")
            # d(delta)/dt is singular where a film passes through eps = 0: clip those spikes
            top = max(float(np.max(sp)), 1.0)
            ax.set_ylim(-1.6 * top, 1.6 * top)
            ax.set_ylabel("effective angular velocity [Hz]\n(clipped at +-1.6 x top speed)")
        ax.set_xlabel("shaft speed [Hz]")
        ax.set_title(b.name)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7, loc="upper left")
    for ax in axes[len(bs):]:
        ax.set_visible(False)
    fig.suptitle("film eccentricities" if quantity == "eps" else
                 "effective hydrodynamic angular velocities omega_J + omega_R - 2 d(delta)/dt (inner), "
                 "omega_R - 2 d(delta)/dt (outer)", fontsize=9 if quantity != "eps" else 11)
    fig.tight_layout()
    return save(fig, stem, formats)


def plot_ring_speed_ratios(run, stem, *, result=None, formats=FORMATS) -> list[Path]:
    plt = _mpl()
    r = run.results
    bs = [b for b in run.bearings if f"{b.name}.ring.speed_ratio" in run.channels and not b.fixed]
    if not bs:
        return []
    fig, ax = plt.subplots(figsize=(7, 4))
    sp = run.speed_hz
    for b in bs:
        ax.plot(*decimate(sp, r[f"{b.name}.ring.speed_ratio"]), lw=0.7, label=b.name)
    _shade(ax, result, lambda tt: float(np.interp(tt, run.t, sp)))
    ax.set_xlabel("shaft speed [Hz]")
    ax.set_ylabel("ring speed / journal speed [-]")
    ax.set_ylim(bottom=0)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    ax.set_title("ring speed ratios")
    fig.tight_layout()
    return save(fig, stem, formats)


def default_orbit_times(result, run, n_max=6) -> list[float]:
    """The middle of every classified range (at most n_max, the longest first), else evenly spaced."""
    rs = sorted(result.get("ranges", []) if result else [], key=lambda r: r["onset_time_s"] - r["end_time_s"])
    times = sorted(0.5 * (r["onset_time_s"] + r["end_time_s"]) for r in rs[:n_max])
    if not times:
        t0, t1 = float(run.t[0]), float(run.t[-1])
        times = list(np.linspace(t0, t1, 6)[1:-1] if t1 > t0 else [t0])
    return times


def plot_orbits(run, stem, times, *, revolutions=20.0, min_window_s=2e-3, formats=FORMATS) -> list[Path]:
    """Journal centre relative to the housing in a window of ``revolutions`` shaft revolutions
    (at least ``min_window_s``) centred on each time; rows = bearings, columns = times; circle of
    the total clearance C_i + C_o (C_i for a fixed ring)."""
    plt = _mpl()
    if not run.bearings or not times:
        return []
    nb, nt = len(run.bearings), len(times)
    fig, axes = plt.subplots(nb, nt, figsize=(2.8 * nt + 0.5, 2.9 * nb + 0.4), squeeze=False)
    for j, tc in enumerate(times):
        f = max(float(np.interp(tc, run.t, run.speed_hz)), 1e-9)
        half = 0.5 * max(revolutions / f, min_window_s)
        sel = (run.t >= tc - half) & (run.t <= tc + half)
        for i, b in enumerate(run.bearings):
            ax = axes[i][j]
            z = b.z[sel]
            ax.plot(1e6 * z.real, 1e6 * z.imag, lw=0.5)
            c = (b.c_inner or 0.0) + (0.0 if b.fixed else (b.c_outer or 0.0))
            if c > 0:
                th = np.linspace(0, 2 * np.pi, 200)
                ax.plot(1e6 * c * np.cos(th), 1e6 * c * np.sin(th), "k--", lw=0.6)
            ax.set_aspect("equal", "datalim")
            ax.tick_params(labelsize=6)
            ax.set_title(f"{b.name}, t = {tc:.3f} s\n{f:.0f} Hz", fontsize=7)
            if j == 0:
                ax.set_ylabel("y [um]", fontsize=7)
            if i == nb - 1:
                ax.set_xlabel("x [um]", fontsize=7)
    fig.suptitle("journal orbits relative to the housing (dashed: clearance)", fontsize=9)
    fig.tight_layout()
    return save(fig, stem, formats)


def plot_force_spectra(run, stem, *, window_s=None, formats=FORMATS) -> list[Path]:
    """Top-view spectrum cascades of the bearing force on the housing (``<b>.housing.Fx`` when
    recorded, else the film force on the journal ``<b>.journal.Fx``) for every bearing ([RotorNoise]
    Fig. 5)."""
    plt = _mpl()
    items = []
    for b in run.bearings:
        for key in (f"{b.name}.housing.Fx", f"{b.name}.journal.Fx"):
            if key in run.channels:
                items.append((b.name, key))
                break
    if not items:
        return []
    fig, axes = _bearing_grid(len(items), plt, size=(6.2, 4.4))
    top = float(np.max(run.speed_hz))
    for ax, (bname, key) in zip(axes, items):
        sg = spectrogram(run.t, run.results[key], run.speed_hz, window_s)
        if sg is None:
            ax.set_visible(False)
            continue
        _, sp, freqs, amp = sg
        sel = freqs <= 2.2 * max(top, 1.0)
        fs, a = pool_columns(freqs[sel], amp[:, sel])
        floor = max(float(a.max()) * 1e-4, 1e-30)
        mesh = ax.pcolormesh(fs, sp, np.log10(np.maximum(a, floor)), shading="auto", cmap="magma",
                             rasterized=True)
        fig.colorbar(mesh, ax=ax, label="log10 force amplitude [N]")
        s = np.linspace(0, top, 50)
        for m, st in ((1, "--"), (2, "-."), (0.5, ":")):
            ax.plot(m * s, s, st, color="w", lw=0.7, label=f"{m:g}x")
        ax.set_ylim(float(np.min(sp)), float(np.max(sp)))
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("shaft speed [Hz]")
        ax.set_title(key)
        ax.legend(fontsize=7, loc="lower right")
    for ax in axes[len(items):]:
        ax.set_visible(False)
    fig.suptitle("bearing force spectra")
    fig.tight_layout()
    return save(fig, stem, formats)


# ------------------------------------------------------------------------------------ Campbell

def rotor_definition(run):
    """The rotor definition of the run: components.<rotor>.parameters.rotor_file (an absolute
    path in the metadata; "" = the default turbocharger rotor), with the run's speed profile."""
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


def plot_campbell_tracks(run, stem, *, classified=None, result=None, n_modes=8, n_speeds=13,
                         formats=FORMATS) -> list[Path]:
    """Campbell diagram of the run's rotor (forward modes filled, backward open) up to the top
    speed of the run, 1x and 0.5x lines, and the measured sub-synchronous tracks by kind."""
    from fmu_rotor.campbell import campbell_data

    plt = _mpl()
    top = float(np.max(run.speed_hz))
    if top <= 0:
        return []
    fig, ax = plt.subplots(figsize=(7.5, 5.2))
    note = ""
    try:
        definition, path = rotor_definition(run)
        data = campbell_data(definition, np.linspace(0.0, 2 * math.pi * top, n_speeds), n_modes)
        s = data.speeds_rad_s / (2 * math.pi)
        f = data.frequency_hz
        fwd = np.array([[len(wh) > k and wh[k] == "forward" for k in range(f.shape[1])] for wh in data.whirl])
        S = np.repeat(s[:, None], f.shape[1], axis=1)
        ax.plot(S[fwd], f[fwd], "o", ms=3, color="C3", label="forward mode (rotor file bearings)")
        ax.plot(S[~fwd], f[~fwd], "s", ms=3, mfc="none", color="C0", label="backward mode")
        note = Path(path).name
        stiff = [b for b in list(definition.bearings) + list(getattr(definition, "supports", ()))
                 if any(v for row in b.k_matrix() for v in row)]
        if not stiff:
            note += ": no linear bearing/support stiffness in the rotor file, free-free modes only"
        shown = np.isfinite(f) & (f <= 1.1 * top)
        if not shown.any():
            lowest = np.nanmin(f) if np.isfinite(f).any() else float("nan")
            note += f"; lowest mode {lowest:.0f} Hz, above the plotted range"
    except Exception as exc:  # noqa: BLE001 - the measured tracks are still worth drawing
        note = f"no Campbell data: {type(exc).__name__}: {exc}"
    sp = np.linspace(0, top, 50)
    ax.plot(sp, sp, "k:", lw=1.0, label="1x")
    ax.plot(sp, 0.5 * sp, "k-.", lw=0.7, label="0.5x")
    tracks = measured_tracks(classified, result)
    for kind in ("Sub1", "Sub2", "Sub3", "TotalInstability"):
        pts = np.array([(w, fr) for k, w, fr in tracks if k == kind])
        if pts.size:
            ax.plot(pts[:, 0], pts[:, 1], ".", ms=4, color=KIND_COLORS[kind], label=f"measured {kind}")
    ax.set_xlim(0, top)
    ax.set_ylim(0, 1.1 * top)
    ax.set_xlabel("shaft speed [Hz]")
    ax.set_ylabel("frequency [Hz]")
    import textwrap

    ax.set_title("Campbell diagram with measured sub-synchronous tracks\n" + "\n".join(textwrap.wrap(note, 95)),
                 fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return save(fig, stem, formats)


# ------------------------------------------------------------------------------------ all plots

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


def analysis_plots(results_dir, out_dir=None, *, result=None, run=None, classified=None, times=None,
                   channels=None, formats=FORMATS, campbell_speeds=13, **options) -> list[Path]:
    """Write every issue-6 plot for a run into ``out_dir`` (default RESULTS_DIR/analysis/);
    ``channels``: extra channels to draw waterfalls of; ``campbell_speeds``: speeds of the
    Campbell grid (each is one eigenvalue problem of the full FE rotor).  Returns the files."""
    from orchestrator.cosim.results import results_path
    from orchestrator.analysis.runup import run_analysis

    src = results_path(results_dir)
    if run is None or result is None:
        result, run, classified, _ = run_analysis(src, **options)
    out = Path(out_dir) if out_dir else src.parent / "analysis"
    for ch in channels or ():
        if ch not in run.channels:
            raise KeyError(f"channel {ch} was not recorded (channels: {', '.join(sorted(run.channels))})")
    files = []
    if len(run.t) < 2:
        return files
    tracks = measured_tracks(classified, result)
    main = waterfall_channel(run)
    wins = classified.windows.T if classified is not None else None
    if main:
        files += plot_waterfall(run.t, run.results[main], run.speed_hz, out / f"waterfall_{main}",
                                title=f"waterfall of {main}", label=main.rsplit(".", 1)[-1], window_s=wins,
                                formats=formats)
    for b in run.bearings:
        files += plot_waterfall(run.t, b.z, run.speed_hz, out / f"waterfall_{b.name}_whirl",
                                title=f"{b.name}: full spectrum of the journal whirl x + i y relative to the "
                                      "housing, classified peaks", label="whirl amplitude",
                                window_s=wins, tracks=[q for q in tracks], formats=formats)
    for ch in channels or ():
        files += plot_waterfall(run.t, run.results[ch], run.speed_hz, out / f"waterfall_{ch}",
                                title=f"waterfall of {ch}", label=ch, scale=1.0,
                                unit=run.info["units"].get(ch, "") or "-", window_s=wins, formats=formats)
    files += plot_film_channels(run, out / "eccentricities", "eps", result=result, formats=formats)
    files += plot_ring_speed_ratios(run, out / "ring_speed_ratios", result=result, formats=formats)
    files += plot_film_channels(run, out / "omega_eff", "omega_eff", result=result, formats=formats)
    files += plot_orbits(run, out / "orbits", times if times is not None else default_orbit_times(result, run),
                         formats=formats)
    files += plot_force_spectra(run, out / "force_spectra", window_s=wins, formats=formats)
    files += plot_campbell_tracks(run, out / "campbell", classified=classified, result=result,
                                  n_speeds=campbell_speeds, formats=formats)
    return files
