"""The standard plots of a run, written next to results.h5 (PNG, matplotlib Agg).

* ``orbits.png``: per bearing, the journal centre relative to the housing (the rotor's station
  x/y minus the bearing's housing.x/y when those are recorded), with the circle of the total
  clearance inner.C + outer.C;
* ``eccentricities.png``: inner and outer film eccentricity ratios of every bearing against
  time and against shaft speed;
* ``ring_speed_ratios.png``: ring speed / journal speed against shaft speed;
* ``waterfall.png``: spectrum cascade (top view) of the first probe's x displacement, frequency
  against shaft speed, with the 1x and 0.5x order lines ([Schweizer] Fig. 7 style).

Which channel is which comes from the results metadata (bearing -> rotor station) and channel
names; a plot whose channels were not recorded is skipped.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from orchestrator.cosim.results import load_results, read_info, results_path


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _speed(r, rotor):
    key = f"{rotor}.omega"
    return r[key] / (2 * np.pi) if key in r.dtype.names else None


def standard_plots(results_dir) -> list[Path]:
    """Write the standard plots into the results directory; returns the files written."""
    path = results_path(results_dir)
    out_dir = path.parent
    r = load_results(path)
    info = read_info(path)
    meta = info["metadata"]
    names = set(r.dtype.names)
    bearings = meta.get("bearings", {})
    comps = meta.get("components", {})
    plt = _mpl()
    written = []
    if len(r) < 2:
        return written
    t = r["time"]

    # ---------------------------------------------------------------- orbits
    orbit = []
    for b, info_b in bearings.items():
        kx, ky = f"{info_b['rotor']}.{info_b['station']}.x", f"{info_b['rotor']}.{info_b['station']}.y"
        if kx in names and ky in names:
            x, y = r[kx].copy(), r[ky].copy()
            if f"{b}.housing.x" in names:
                x -= r[f"{b}.housing.x"]
            if f"{b}.housing.y" in names:
                y -= r[f"{b}.housing.y"]
            p = comps.get(b, {}).get("parameters", {})
            c = (p.get("inner.C") or 0.0) + (0.0 if p.get("ring.fixed") else (p.get("outer.C") or 0.0))
            orbit.append((b, x, y, c))
    if orbit:
        fig, axes = plt.subplots(1, len(orbit), figsize=(5 * len(orbit), 5), squeeze=False)
        for ax, (b, x, y, c) in zip(axes[0], orbit):
            ax.plot(1e6 * x, 1e6 * y, lw=0.4)
            if c > 0:
                th = np.linspace(0, 2 * np.pi, 200)
                ax.plot(1e6 * c * np.cos(th), 1e6 * c * np.sin(th), "k--", lw=0.8,
                        label="clearance " + ("C_i" if comps.get(b, {}).get("parameters", {}).get("ring.fixed")
                                              else "C_i + C_o"))
                ax.legend(loc="upper right", fontsize=8)
            ax.set_aspect("equal", "datalim")
            ax.set_xlabel("x [um]")
            ax.set_ylabel("y [um]")
            ax.set_title(f"{b}: journal relative to housing")
            ax.grid(True, lw=0.3)
        fig.tight_layout()
        written.append(_save(fig, out_dir / "orbits.png", plt))

    # ---------------------------------------------------------------- eccentricities
    ecc = [(b, f) for b in bearings for f in ("inner", "outer") if f"{b}.{f}.eps" in names]
    if ecc:
        rotor = next(iter(bearings.values()))["rotor"]
        speed = _speed(r, rotor)
        ncol = 2 if speed is not None else 1
        fig, axes = plt.subplots(1, ncol, figsize=(6 * ncol, 4), squeeze=False)
        for b, f in ecc:
            axes[0][0].plot(t, r[f"{b}.{f}.eps"], lw=0.5, label=f"{b} {f}")
            if speed is not None:
                axes[0][1].plot(speed, r[f"{b}.{f}.eps"], lw=0.5, label=f"{b} {f}")
        axes[0][0].set_xlabel("time [s]")
        if speed is not None:
            axes[0][1].set_xlabel("shaft speed [Hz]")
        for ax in axes[0]:
            ax.set_ylabel("eccentricity ratio [-]")
            ax.set_ylim(0, 1)
            ax.grid(True, lw=0.3)
            ax.legend(fontsize=7)
        fig.suptitle("film eccentricities")
        fig.tight_layout()
        written.append(_save(fig, out_dir / "eccentricities.png", plt))

    # ---------------------------------------------------------------- ring speed ratios
    rings = [b for b in bearings if f"{b}.ring.speed_ratio" in names]
    if rings:
        rotor = bearings[rings[0]]["rotor"]
        speed = _speed(r, rotor)
        fig, ax = plt.subplots(figsize=(6, 4))
        xs = speed if speed is not None else t
        for b in rings:
            ax.plot(xs, r[f"{b}.ring.speed_ratio"], lw=0.8, label=b)
        ax.set_xlabel("shaft speed [Hz]" if speed is not None else "time [s]")
        ax.set_ylabel("ring speed / journal speed [-]")
        ax.set_ylim(bottom=0)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=8)
        ax.set_title("ring speed ratios")
        fig.tight_layout()
        written.append(_save(fig, out_dir / "ring_speed_ratios.png", plt))

    # ---------------------------------------------------------------- waterfall
    rotors = {v["rotor"] for v in bearings.values()}
    stations = {f"{v['rotor']}.{v['station']}" for v in bearings.values()}
    probe = None
    for rot in sorted(rotors):
        cands = [n for n in r.dtype.names if n.startswith(rot + ".") and n.endswith(".x")
                 and n[:-2] not in stations]
        if cands:
            probe, prot = cands[0], rot
            break
    if probe is None and stations:  # no probe recorded: use the first station
        probe = sorted(stations)[0] + ".x"
        prot = probe.split(".", 1)[0]
        if probe not in names:
            probe = None
    if probe is not None and f"{prot}.omega" in names:
        fig = waterfall(r["time"], r[probe], r[f"{prot}.omega"] / (2 * np.pi), title=f"waterfall of {probe}",
                        plt=plt)
        if fig is not None:
            written.append(_save(fig, out_dir / "waterfall.png", plt))
    return written


def waterfall(t, signal, speed_hz, *, n_windows: int = 80, title: str = "", plt=None):
    """Top-view spectrum cascade: amplitude spectra of Hann-windowed blocks against the mean
    shaft speed of each block, with the 1x and 0.5x order lines; None if the record is too short.
    The spectra are those of orchestrator.analysis.spectra.amplitude_spectrogram (window 1/sqrt(shaft
    acceleration), docs/analysis.md); ``frb-cosim analyze --plots`` draws the full set."""
    from orchestrator.analysis.spectra import amplitude_spectrogram as spectrogram

    plt = plt or _mpl()
    if len(t) < 64:
        return None
    sg = spectrogram(t, signal, speed_hz, max_windows=max(2, 2 * n_windows))
    if sg is None:
        return None
    _, speeds, freqs, spec = sg
    fig, ax = plt.subplots(figsize=(7, 5))
    amp = 1e6 * spec
    floor = max(amp.max() * 1e-4, 1e-12)
    mesh = ax.pcolormesh(freqs, speeds, np.log10(np.maximum(amp, floor)), shading="auto", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label="log10 amplitude [um]")
    top = speeds.max() if speeds.size else 1.0
    fmax = min(freqs[-1], 1.5 * max(top, 1.0))
    sp = np.linspace(0, top, 50)
    ax.plot(sp, sp, "--", color="tab:red", lw=0.9, label="1x")
    ax.plot(0.5 * sp, sp, ":", color="tab:orange", lw=1.2, label="0.5x")
    ax.set_xlim(0, fmax)
    lo, hi = float(speeds.min()), float(top)
    if hi <= lo:  # a run at constant speed: a band around it
        pad = max(0.05 * abs(hi), 1.0)
        lo, hi = lo - pad, hi + pad
    ax.set_ylim(lo, hi)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("shaft speed [Hz]")
    ax.set_title(title)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return fig


def _save(fig, path: Path, plt) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
