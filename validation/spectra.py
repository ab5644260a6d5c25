"""Spectral signatures of run-up records, used by the paper-case validation and its tests.

Plain numpy, independent of ``orchestrator.analysis.runup`` (the product's classifier), so that
the validation measures the physics with a second, simple tool:

* :func:`amplitude_spectrum`: one-sided amplitude spectrum of a Hann-windowed block [m];
* :func:`spectrogram`: block spectra along a record with the mean shaft speed of each block;
  given the shaft angle, the 1x component (with the run-up's chirp) is removed from each block
  by least squares first and its amplitude kept;
* :func:`subsync_track`: per block, the largest spectral peak below ``max_ratio`` x shaft speed
  (the sub-synchronous component) and the 1x amplitude;
* :func:`whirl_ranges`: time ranges in which the sub-synchronous peak dominates (amplitude above
  ``threshold`` times the 1x amplitude and above an absolute floor).

A Hann window's amplitude spectrum, scaled by ``2 / sum(window)``, reads the amplitude of a
sinusoid at a bin centre exactly; between bins it reads up to 15 % low (scalloping).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def amplitude_spectrum(t, x, t0=None, t1=None):
    """Return (frequencies [Hz], amplitudes [unit of x]) of x on [t0, t1] (whole record if None).

    The mean is removed (static deflection) and a Hann window applied."""
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    sel = np.ones(t.size, bool)
    if t0 is not None:
        sel &= t >= t0
    if t1 is not None:
        sel &= t <= t1
    ts, xs = t[sel], x[sel]
    if ts.size < 16:
        raise ValueError(f"too few samples ({ts.size}) in [{t0}, {t1}] s for a spectrum")
    dt = float(np.median(np.diff(ts)))
    w = np.hanning(ts.size)
    amp = 2.0 * np.abs(np.fft.rfft((xs - xs.mean()) * w)) / w.sum()
    return np.fft.rfftfreq(ts.size, dt), amp


@dataclass
class Spectrogram:
    time_s: np.ndarray       # block centre times [s]
    speed_hz: np.ndarray     # mean shaft speed of each block [Hz]
    freq_hz: np.ndarray      # frequency axis [Hz]
    amp: np.ndarray          # (blocks, frequencies) amplitudes [unit of the signal]
    sync_amp: np.ndarray | None = None   # 1x amplitude per block (least squares), if phi given


def shaft_angle(t, omega):
    """Shaft angle [rad] by trapezoidal integration of the shaft speed omega [rad/s]."""
    t = np.asarray(t, float)
    omega = np.asarray(omega, float)
    return np.concatenate([[0.0], np.cumsum(0.5 * (omega[1:] + omega[:-1]) * np.diff(t))])


def spectrogram(t, x, speed_hz, window_s=0.04, hop_s=None, phi=None) -> Spectrogram:
    """Hann-windowed block spectra of x (blocks of ``window_s``, stepped by ``hop_s``, default
    window/2) with the block-mean shaft speed ``speed_hz`` [Hz]. With the shaft angle ``phi``
    [rad], each block's 1x part ``a cos(phi) + b sin(phi)`` is fitted (least squares, with a
    constant) and removed before the transform; ``sync_amp`` holds ``hypot(a, b)``."""
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    speed_hz = np.asarray(speed_hz, float)
    dt = float(np.median(np.diff(t)))
    n = int(round(window_s / dt))
    if n < 16 or n > t.size:
        raise ValueError(f"window_s = {window_s} s gives {n} samples; the record has {t.size} "
                         f"samples of {dt} s")
    hop = max(1, int(round((hop_s or window_s / 2) / dt)))
    starts = np.arange(0, t.size - n + 1, hop)
    w = np.hanning(n)
    freqs = np.fft.rfftfreq(n, dt)
    amp = np.empty((starts.size, freqs.size))
    tc = np.empty(starts.size)
    sp = np.empty(starts.size)
    sync = None if phi is None else np.empty(starts.size)
    for k, a in enumerate(starts):
        seg = x[a:a + n]
        if phi is not None:
            ph = np.asarray(phi[a:a + n], float)
            basis = np.column_stack([np.cos(ph), np.sin(ph), np.ones(n)])
            coef = np.linalg.lstsq(basis, seg, rcond=None)[0]
            seg = seg - basis @ coef
            sync[k] = float(np.hypot(coef[0], coef[1]))
        amp[k] = 2.0 * np.abs(np.fft.rfft((seg - seg.mean()) * w)) / w.sum()
        tc[k] = t[a:a + n].mean()
        sp[k] = speed_hz[a:a + n].mean()
    return Spectrogram(tc, sp, freqs, amp, sync)


@dataclass
class SubsyncTrack:
    time_s: np.ndarray
    speed_hz: np.ndarray
    sub_freq_hz: np.ndarray   # frequency of the largest peak in (min_freq, max_ratio * speed)
    sub_amp: np.ndarray       # its amplitude
    sync_amp: np.ndarray      # largest amplitude within +-8 % of the shaft speed


def subsync_track(sg: Spectrogram, max_ratio=0.8, min_freq_hz=None) -> SubsyncTrack:
    """Per block of ``sg``: the largest peak with frequency in (min_freq_hz, max_ratio x speed)
    and the synchronous (1x) amplitude (the least-squares one if ``sg`` has it, else the largest
    line within +-8 % of the shaft speed). ``min_freq_hz`` defaults to 3 frequency bins."""
    f = sg.freq_hz
    df = f[1] - f[0]
    lo = 3 * df if min_freq_hz is None else min_freq_hz
    m = sg.time_s.size
    sub_f = np.zeros(m)
    sub_a = np.zeros(m)
    syn_a = np.zeros(m)
    for k in range(m):
        s = sg.speed_hz[k]
        band = (f > lo) & (f < max_ratio * s)
        if band.any():
            i = np.argmax(np.where(band, sg.amp[k], -1.0))
            sub_f[k], sub_a[k] = f[i], sg.amp[k, i]
        if sg.sync_amp is not None:
            syn_a[k] = sg.sync_amp[k]
            continue
        near = np.abs(f - s) <= max(0.08 * s, 1.5 * df)
        if near.any():
            syn_a[k] = sg.amp[k, near].max()
    return SubsyncTrack(sg.time_s, sg.speed_hz, sub_f, sub_a, syn_a)


@dataclass
class WhirlRange:
    onset_time_s: float
    end_time_s: float
    onset_speed_hz: float
    end_speed_hz: float
    median_freq_hz: float
    median_ratio: float       # median sub-synchronous frequency / shaft speed
    peak_amp: float


def whirl_ranges(tr: SubsyncTrack, threshold=1.0, floor=0.0, min_blocks=3, gap_blocks=2):
    """Time ranges where the sub-synchronous amplitude exceeds ``threshold`` x the 1x amplitude
    and ``floor``; runs shorter than ``min_blocks`` are dropped, gaps up to ``gap_blocks`` bridged."""
    on = (tr.sub_amp > threshold * tr.sync_amp) & (tr.sub_amp > floor)
    idx = np.flatnonzero(on)
    ranges = []
    if idx.size == 0:
        return ranges
    groups = [[idx[0]]]
    for i in idx[1:]:
        if i - groups[-1][-1] <= gap_blocks + 1:
            groups[-1].append(i)
        else:
            groups.append([i])
    for g in groups:
        if len(g) < min_blocks:
            continue
        a, b = g[0], g[-1]
        sel = np.arange(a, b + 1)
        sel = sel[on[sel]]
        ranges.append(WhirlRange(
            float(tr.time_s[a]), float(tr.time_s[b]), float(tr.speed_hz[a]), float(tr.speed_hz[b]),
            float(np.median(tr.sub_freq_hz[sel])),
            float(np.median(tr.sub_freq_hz[sel] / np.maximum(tr.speed_hz[sel], 1e-9))),
            float(tr.sub_amp[sel].max())))
    return ranges
