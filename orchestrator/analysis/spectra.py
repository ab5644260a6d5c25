"""Short-time spectra of a run-up signal: Hann windows along the run, the 1x fit, peaks.

The method (window length from the shaft acceleration, 4x zero padding, Hann-energy amplitudes
within +-3 bins, parabolic peak interpolation) is explained in docs/analysis.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PEAK_HALF_BINS = 3.0      # energy of a component: +-3 native bins around its peak (Hann main lobe +-2)
PAD = 4                   # zero padding factor of the short-time spectra


def auto_window(t, speed_hz) -> float:
    """Window length [s]: 1/sqrt(a) for a shaft acceleration a [Hz/s] (resolution 1/T equal to the
    1x drift a T within the window), clipped to [32 samples, duration / 4]."""
    dur = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    if len(t) > 2:
        a = np.abs(np.diff(speed_hz)) / np.maximum(np.diff(t), 1e-300)
        acc = float(np.percentile(a, 90))
    else:
        acc = 0.0
    win = 1.0 / math.sqrt(acc) if acc > 0 else 0.1
    return float(min(max(win, 32 * dt), max(dur / 4.0, 32 * dt)))


def uniform(t, *arrays):
    """Resample onto a uniform grid of the median step when the samples are not uniform."""
    dt = np.diff(t)
    med = float(np.median(dt))
    if np.all(np.abs(dt - med) <= 1e-6 * med):
        return t, arrays, med
    tu = np.arange(t[0], t[-1] + 0.5 * med, med)
    out = []
    for a in arrays:
        if a is None:
            out.append(None)
        elif np.iscomplexobj(a):
            out.append(np.interp(tu, t, a.real) + 1j * np.interp(tu, t, a.imag))
        else:
            out.append(np.interp(tu, t, a))
    return tu, tuple(out), med


@dataclass
class Windows:
    """Geometry of the short-time analysis."""

    starts: np.ndarray      # first sample of each window
    n: int                  # samples per window
    nfft: int
    dt: float
    hann: np.ndarray
    freqs: np.ndarray       # two-sided, fftshifted [Hz]
    t_c: np.ndarray         # window centres [s]
    f_shaft: np.ndarray     # Hann-weighted mean shaft speed [Hz]

    @property
    def T(self) -> float:
        return self.n * self.dt

    @property
    def df(self) -> float:
        return 1.0 / self.T


def make_windows(t, speed_hz, window_s, overlap) -> Windows | None:
    n_all = len(t)
    dt = float(np.median(np.diff(t))) if n_all > 1 else 1.0
    n = int(round(window_s / dt))
    if n < 16 or n > n_all:
        return None
    hop = max(1, int(round(n * (1.0 - overlap))))
    starts = np.arange(0, n_all - n + 1, hop)
    hann = np.hanning(n + 2)[1:-1]          # strictly positive Hann (no zero end samples)
    nfft = PAD * (1 << int(math.ceil(math.log2(n))))
    freqs = np.fft.fftshift(np.fft.fftfreq(nfft, dt))
    idx = starts[:, None] + np.arange(n)[None, :]
    t_c = t[starts] + 0.5 * (n - 1) * dt
    f_shaft = (speed_hz[idx] * hann).sum(axis=1) / hann.sum()
    return Windows(starts, n, nfft, dt, hann, freqs, t_c, f_shaft)


def segments(w: Windows, x):
    idx = w.starts[:, None] + np.arange(w.n)[None, :]
    return x[idx]


def remove_sync(w: Windows, z, phi, rows=None):
    """Per window (all, or the indices ``rows``): weighted least-squares fit of
    c0 + a e^{i phi} + b e^{-i phi} to z.  Returns (residual segments, a, b): a is the forward,
    b the backward 1x component (complex amplitudes at absolute shaft angle)."""
    starts = w.starts if rows is None else w.starts[rows]
    idx = starts[:, None] + np.arange(w.n)[None, :]
    Z = z[idx]
    P = phi[idx]
    ph0 = P[:, :1]
    e = np.exp(1j * (P - ph0))
    basis = np.stack([np.ones_like(e), e, np.conj(e)], axis=2)          # (k, n, 3)
    Bw = basis * w.hann[None, :, None]
    A = np.einsum("kni,knj->kij", np.conj(basis), Bw)                   # (k, 3, 3)
    rhs = np.einsum("kni,kn->ki", np.conj(Bw), Z)
    coef = np.zeros((Z.shape[0], 3), dtype=complex)
    cond = np.linalg.cond(A)
    ok = np.isfinite(cond) & (cond < 1e8)
    if ok.any():
        coef[ok] = np.linalg.solve(A[ok], rhs[ok][:, :, None])[:, :, 0]
    # fewer than ~1 revolution in the window: the 1x basis is degenerate, remove the mean only
    coef[~ok, 0] = (Z[~ok] * w.hann[None, :]).sum(axis=1) / w.hann.sum()
    resid = Z - np.einsum("kni,ki->kn", basis, coef)
    a = coef[:, 1] * np.exp(-1j * ph0[:, 0])
    b = coef[:, 2] * np.exp(1j * ph0[:, 0])
    return resid, a, b


def spectra(w: Windows, segs):
    """Two-sided, fftshifted complex spectra of Hann-weighted segments, normalised so that a tone
    A e^{i 2 pi f t} on a bin has |S| = A."""
    S = np.fft.fftshift(np.fft.fft(segs * w.hann[None, :], n=w.nfft, axis=1), axes=1)
    return S / w.hann.sum()


def tone_amplitude(w: Windows, S_row, f0) -> float:
    """Amplitude of the component at f0 from the Hann energy within +-3 bins (Parseval)."""
    sel = np.abs(w.freqs - f0) <= PEAK_HALF_BINS * w.df
    # |S|^2 summed over the padded bins of a tone = A^2 nfft sum(w^2) / (sum w)^2
    e = float(np.sum(np.abs(S_row[sel]) ** 2))
    norm = w.nfft * float(np.sum(w.hann ** 2)) / float(w.hann.sum()) ** 2
    return math.sqrt(e / norm)


def _interp_peak(w: Windows, mag, i) -> float:
    if 0 < i < len(mag) - 1 and mag[i - 1] > 0 and mag[i + 1] > 0 and mag[i] > 0:
        a, b, c = np.log(mag[i - 1]), np.log(mag[i]), np.log(mag[i + 1])
        den = a - 2 * b + c
        p = 0.5 * (a - c) / den if den < 0 else 0.0
        p = max(-0.5, min(0.5, p))
    else:
        p = 0.0
    return float(w.freqs[i] + p * (w.freqs[1] - w.freqs[0]))


#: a further peak must reach this fraction of the largest peak's height: Hann sidelobes stay
#: below 0.027 (-31.5 dB) of their main lobe, so no sidelobe of the dominant component counts
_SIDELOBE = 0.05


def band_peaks(w: Windows, S_row, f_lo, f_hi, n_peaks=3):
    """Local maxima of |S| in [f_lo, f_hi] (forward), largest first.  Peaks are at least 6 bins
    apart (their +-3-bin energy windows do not overlap) and at least 0.05 of the largest peak's
    height.  Returns (list of (frequency [Hz], amplitude [m], peak height |S| [m]), median level
    of |S| in the band [m])."""
    sel = np.nonzero((w.freqs >= f_lo) & (w.freqs <= f_hi))[0]
    if sel.size < 5:
        return [], 0.0
    mag = np.abs(S_row)
    m = mag[sel]
    level = float(np.median(m))
    loc = np.nonzero((m[1:-1] >= m[:-2]) & (m[1:-1] > m[2:]))[0] + 1
    loc = loc[np.argsort(-m[loc])]
    out = []
    sep = 2.0 * PEAK_HALF_BINS * w.df
    for j in loc:
        i = int(sel[j])
        if out and mag[i] < _SIDELOBE * out[0][2]:
            break
        f = _interp_peak(w, mag, i)
        if any(abs(f - q[0]) < sep for q in out):
            continue
        out.append((f, tone_amplitude(w, S_row, f), float(mag[i])))
        if len(out) >= n_peaks:
            break
    return out, level


def dtft(w: Windows, seg, f, t0) -> complex:
    """Hann-weighted Fourier coefficient of one segment at frequency f (absolute time phase)."""
    tt = t0 + np.arange(w.n) * w.dt
    return complex(np.sum(seg * w.hann * np.exp(-2j * math.pi * f * tt)) / w.hann.sum())


# ----------------------------------------------------------------------------------- classification


def detrend(segs):
    """Per row, the residual of a least-squares straight line a + b k (k = sample index): a run-up's
    drift and static offset within a window, which mean removal alone leaks into the low bins."""
    n = segs.shape[-1]
    k = np.arange(n, dtype=float) - 0.5 * (n - 1)
    mean = segs.mean(axis=-1, keepdims=True)
    slope = (segs * k).sum(axis=-1, keepdims=True) / float(np.sum(k * k))
    return segs - mean - slope * k


def amplitude_spectrogram(t, x, speed_hz, window_s=None, overlap=0.75, max_windows=400):
    """Short-time amplitude spectra of a channel for display (the windows of :func:`make_windows`,
    each window's straight-line trend removed, :func:`detrend`).

    Real ``x``: one-sided amplitude spectrum (a tone A cos(2 pi f t) shows A).  Complex ``x``
    (x + i y): two-sided, negative frequencies = backward whirl (A e^{i 2 pi f t} shows A at +f).
    At most ``max_windows`` windows, evenly picked. Returns (t_c [s], speed [Hz] per window,
    freqs [Hz], amplitude (windows, freqs)); None if the record is shorter than one window."""
    t = np.asarray(t, dtype=float)
    tu, (xu, su), _ = uniform(t, np.asarray(x), np.asarray(speed_hz, dtype=float))
    w = make_windows(tu, su, window_s or auto_window(tu, su), overlap)
    if w is None:
        return None
    keep = np.arange(len(w.starts))
    if len(keep) > max_windows:
        keep = np.linspace(0, len(keep) - 1, max_windows).round().astype(int)
    seg = detrend(segments(w, xu)[keep])
    if np.iscomplexobj(seg):
        freqs, amp = w.freqs, np.abs(spectra(w, seg))
    else:
        freqs = np.fft.rfftfreq(w.nfft, w.dt)
        amp = 2.0 * np.abs(np.fft.rfft(seg * w.hann[None, :], n=w.nfft, axis=1)) / w.hann.sum()
        amp[:, 0] *= 0.5
    return w.t_c[keep], w.f_shaft[keep], freqs, amp
