"""Run-up analysis: short-time spectra, sub-synchronous classification and scalar responses.

``analyze(results_dir, **options) -> dict`` reads ``results.h5`` (orchestrator.cosim.results) and
returns the object of the public contract "frb-cosim analysis 1" (docs/analysis.md);
``write_analysis`` writes it as ``analysis.json``.

Method (docs/analysis.md explains it with the choices and tolerances):

1. Signals. Per bearing, the journal centre relative to the housing, as the complex whirl
   signal z = x + i y (positive frequencies = forward whirl, negative = backward).  The shaft
   angle phi is rotor.phi if recorded, else the integral of rotor.omega.
2. Short-time spectra. Hann windows of length T (default 1/sqrt(shaft acceleration in Hz/s),
   which balances the frequency resolution 1/T against the drift a T of the 1x line within a
   window), 75 % overlap, zero-padded 4x.  In each window the mean and the forward and backward
   1x components (a e^{i phi}, b e^{-i phi}) are removed by weighted least squares; |a| is the
   1x (unbalance) amplitude.
3. Peaks. In the residual's forward band 0.03 ... 0.92 x shaft speed the largest local maxima
   are taken; the amplitude of a component is the Hann-energy within +-3 bins of its peak
   (Parseval: exact for a pure tone, insensitive to scalloping and to the chirp of a run-up),
   its frequency the parabolic interpolation of the log spectrum.  A peak counts when it is at
   least ``rel_threshold`` x the 1x amplitude, at least ``floor_clearance`` x the bearing's inner
   clearance and ``prominence`` x the median level of the band.
4. Attribution (seed 002 App. A.2): inner-film whirl near 0.5 (omega_J + omega_R), outer-film
   whirl near 0.5 omega_R (ring speed from <bearing>.ring.omega; a fixed ring has omega_R = 0, so
   plain-bearing oil whirl is near 0.5 omega_J, seed 002 App. C.1).  Inner whirl is Sub1 when it
   excites the conical mode, Sub2 for the translational mode: the conical part (z_2 - z_1)/2 of
   the two bearings' whirl at that frequency is larger than the translational part (z_1 + z_2)/2,
   i.e. their phase differs by more than 90 deg; the label is decided per segment of an inner
   whirl range between frequency jumps (the Sub1 -> Sub2 bifurcation), by the majority of the
   segment's first third.  Outer whirl is Sub3.  Total Instability
   (seed 002 sec. 3, App. C.2.2): a sub-synchronous component with the inner and outer film
   eccentricities of one bearing both above ``ti_eps`` (window mean) and, when the ring position
   is recorded, the inner film (journal - ring) and outer film (ring - bore) whirling at one
   frequency (dominant peaks within 2 bins).
5. Ranges. Per kind, windows above threshold start a range, which continues while the component
   stays above ``hysteresis`` x threshold; gaps of up to ``max_gap`` windows are bridged and
   ranges of fewer than ``min_windows`` windows dropped.  Onset and end are where the amplitude
   track crosses 1/sqrt(2) of the range's median amplitude (for a component switched on at once,
   the Hann window centre at which half its energy is inside), interpolated between window
   centres.  Synchronous ranges fill the time not covered by any sub-synchronous range.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from orchestrator.cosim.results import load_results, read_info, results_path

FORMAT = "frb-cosim analysis 1"
ANALYSIS_FILE = "analysis.json"
KINDS = ("synchronous", "Sub1", "Sub2", "Sub3", "TotalInstability")
SUB_KINDS = KINDS[1:]
_PEAK_HALF_BINS = 3.0      # energy of a component: +-3 native bins around its peak (Hann main lobe +-2)
_PAD = 4                   # zero padding factor of the short-time spectra


class AnalysisError(ValueError):
    """The results cannot be analysed (the message says which channel or setting is missing)."""


@dataclass(frozen=True)
class AnalysisOptions:
    """Settings of the classification; every one can be passed to :func:`analyze` by name."""

    window_s: float | None = None      # short-time window [s]; None: 1/sqrt(shaft acceleration [Hz/s])
    overlap: float = 0.75              # window overlap fraction, 0 <= overlap < 1
    rel_threshold: float = 0.2         # sub-synchronous amplitude / 1x amplitude to count
    floor_clearance: float = 0.02      # absolute floor: fraction of the bearing's inner clearance
    floor_m: float = 1.0e-7            # absolute floor [m] when the clearance is not known
    prominence: float = 4.0            # peak / median spectral level of the sub-synchronous band
    band: tuple = (0.03, 0.92)         # sub-synchronous search band, fraction of shaft speed
    inner_tol: tuple = (0.4, 1.2)      # accepted f / (0.5 (f_J + f_R)) for inner-film whirl
    outer_tol: tuple = (0.5, 1.5)      # accepted f / (0.5 f_R) for outer-film whirl
    ti_eps: float = 0.85               # Total Instability: inner and outer eps (window mean) above
    sync_bins: float = 2.0             # Total Instability: inner/outer film peaks within these bins
    hysteresis: float = 0.7            # a range continues down to this fraction of the threshold
    min_windows: int = 3               # shortest range, in windows above threshold
    max_gap: int = 2                   # windows below threshold bridged inside a range
    min_revolutions: float = 4.0       # windows with fewer shaft revolutions are not classified
    jump_rel: float = 0.04             # inner whirl: a frequency jump above this fraction (and one
                                       # bin) between windows is a bifurcation (Sub1 <-> Sub2)

    def check(self) -> "AnalysisOptions":
        def bad(name, why):
            raise ValueError(f"analysis option {name} = {getattr(self, name)!r}: {why}")

        if self.window_s is not None and not (isinstance(self.window_s, (int, float))
                                              and math.isfinite(self.window_s) and self.window_s > 0):
            bad("window_s", "must be a positive number of seconds (or None for automatic)")
        if not 0.0 <= self.overlap < 1.0:
            bad("overlap", "must be in [0, 1)")
        for name in ("rel_threshold", "floor_clearance", "floor_m", "prominence", "ti_eps", "sync_bins",
                     "min_revolutions", "jump_rel"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                bad(name, "must be a finite number >= 0")
        if not 0.0 < self.hysteresis <= 1.0:
            bad("hysteresis", "must be in (0, 1]")
        for name in ("band", "inner_tol", "outer_tol"):
            v = tuple(getattr(self, name))
            if len(v) != 2 or not (0 <= v[0] < v[1]) or not all(math.isfinite(x) for x in v):
                bad(name, "must be two numbers lo < hi, lo >= 0")
        if self.band[1] >= 1.0:
            bad("band", "upper end must be below 1 (the 1x line)")
        for name in ("min_windows", "max_gap"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (1 if name == "min_windows" else 0):
                bad(name, "must be an integer >= 1" if name == "min_windows" else "must be an integer >= 0")
        return self


def options_from(**kw) -> AnalysisOptions:
    names = {f.name for f in fields(AnalysisOptions)}
    unknown = sorted(set(kw) - names)
    if unknown:
        raise ValueError(f"unknown analysis option(s) {', '.join(unknown)} (allowed: {', '.join(sorted(names))})")
    return replace(AnalysisOptions(), **kw).check()


# ----------------------------------------------------------------------------------- run data

@dataclass
class BearingSignals:
    name: str
    rotor: str
    station: str
    channel: str                      # name of the whirl signal, "<rotor>.<station>.x+iy"
    z: np.ndarray                     # journal relative to housing, x + i y [m]
    ring_omega: np.ndarray | None     # [rad/s]; zeros for a fixed ring
    fixed: bool
    c_inner: float | None             # radial clearances [m] from the parameters
    c_outer: float | None
    z_ring: np.ndarray | None = None  # ring centre relative to the bore, x + i y [m]
    z_journal_ring: np.ndarray | None = None   # journal relative to ring [m]
    eps_inner: np.ndarray | None = None
    eps_outer: np.ndarray | None = None


@dataclass
class RunData:
    path: Path
    info: dict
    t: np.ndarray
    omega: np.ndarray                 # shaft speed [rad/s]
    phi: np.ndarray                   # shaft angle [rad]
    speed_channel: str
    bearings: list
    channels: set
    results: np.ndarray
    notes: list = field(default_factory=list)

    @property
    def speed_hz(self) -> np.ndarray:
        return self.omega / (2.0 * math.pi)


def _param(comps, comp, name):
    v = comps.get(comp, {}).get("parameters", {}).get(name)
    return v


def load_run(results_dir) -> RunData:
    """Read the results and put together the signals the classification needs."""
    path = results_path(results_dir)
    try:
        info = read_info(path)
        r = load_results(path)
    except BlockingIOError as exc:
        raise AnalysisError(f"cannot read {path}: it is locked by another process (is a run still "
                            f"writing it?): {exc}") from None
    except (OSError, KeyError) as exc:
        raise AnalysisError(f"cannot read {path} as frb-cosim results: {type(exc).__name__}: {exc}") from None
    names = set(r.dtype.names) - {"time"}
    meta = info.get("metadata", {}) or {}
    bearings_meta = meta.get("bearings", {}) or {}
    comps = meta.get("components", {}) or {}
    notes = []
    if len(r) == 0:
        raise AnalysisError(f"{path} has no rows (run status {info['status']}: {info['message'] or 'no message'})")
    t = np.asarray(r["time"], dtype=float)
    if bearings_meta:
        rotor = next(iter(bearings_meta.values()))["rotor"]
    else:
        rotors = [n for n, c in comps.items() if c.get("model_identifier") == "FlexibleRotor"]
        rotor = rotors[0] if rotors else None
    if rotor is None:
        cands = sorted(n for n in names if n.endswith(".omega") and n.count(".") == 1)
        rotor = cands[0].split(".")[0] if cands else "rotor"
    speed_channel = f"{rotor}.omega"
    if speed_channel not in names:
        raise AnalysisError(f"{path}: the shaft speed channel {speed_channel} was not recorded "
                            f"(channels: {', '.join(sorted(names)) or 'none'})")
    omega = np.asarray(r[speed_channel], dtype=float)
    if f"{rotor}.phi" in names:
        phi = np.asarray(r[f"{rotor}.phi"], dtype=float)
    else:
        phi = np.concatenate([[0.0], np.cumsum(0.5 * (omega[1:] + omega[:-1]) * np.diff(t))])
    bearings = []
    for b, bm in bearings_meta.items():
        rot, st = bm["rotor"], bm["station"]
        kx, ky = f"{rot}.{st}.x", f"{rot}.{st}.y"
        if kx not in names or ky not in names:
            notes.append(f"bearing {b}: journal channels {kx}/{ky} not recorded, not classified")
            continue
        hx = r[f"{b}.housing.x"] if f"{b}.housing.x" in names else 0.0
        hy = r[f"{b}.housing.y"] if f"{b}.housing.y" in names else 0.0
        z = (r[kx] - hx) + 1j * (r[ky] - hy)
        fixed = bool(_param(comps, b, "ring.fixed"))
        if fixed:
            ring_omega = np.zeros_like(t)
        elif f"{b}.ring.omega" in names:
            ring_omega = np.asarray(r[f"{b}.ring.omega"], dtype=float)
        else:
            ring_omega = None
            notes.append(f"bearing {b}: {b}.ring.omega not recorded, inner/outer whirl not attributed")
        ci, co = _param(comps, b, "inner.C"), _param(comps, b, "outer.C")
        bs = BearingSignals(b, rot, st, f"{rot}.{st}.x+iy", z, ring_omega, fixed,
                            float(ci) if isinstance(ci, (int, float)) and ci > 0 else None,
                            float(co) if isinstance(co, (int, float)) and co > 0 else None)
        if not fixed and f"{b}.ring.x" in names and f"{b}.ring.y" in names:
            zr = r[f"{b}.ring.x"] + 1j * r[f"{b}.ring.y"]
            zh = (hx + (r[f"{b}.mount.x"] if f"{b}.mount.x" in names else 0.0)) + \
                1j * (hy + (r[f"{b}.mount.y"] if f"{b}.mount.y" in names else 0.0))
            bs.z_ring = zr - zh
            bs.z_journal_ring = (r[kx] + 1j * r[ky]) - zr
        if f"{b}.inner.eps" in names:
            bs.eps_inner = np.asarray(r[f"{b}.inner.eps"], dtype=float)
        if f"{b}.outer.eps" in names and not fixed:
            bs.eps_outer = np.asarray(r[f"{b}.outer.eps"], dtype=float)
        bearings.append(bs)
    if not bearings_meta:
        notes.append("the results metadata names no bearings: nothing to classify")
    return RunData(path, info, t, omega, phi, speed_channel, bearings, names, r, notes)


# ------------------------------------------------------------------------------ short-time spectra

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
    nfft = _PAD * (1 << int(math.ceil(math.log2(n))))
    freqs = np.fft.fftshift(np.fft.fftfreq(nfft, dt))
    idx = starts[:, None] + np.arange(n)[None, :]
    t_c = t[starts] + 0.5 * (n - 1) * dt
    f_shaft = (speed_hz[idx] * hann).sum(axis=1) / hann.sum()
    return Windows(starts, n, nfft, dt, hann, freqs, t_c, f_shaft)


def _segments(w: Windows, x):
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
    sel = np.abs(w.freqs - f0) <= _PEAK_HALF_BINS * w.df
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
    sep = 2.0 * _PEAK_HALF_BINS * w.df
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

@dataclass
class Detection:
    kind: str
    f: float
    amp: float
    strong: bool          # above the full threshold (weak: above hysteresis x threshold)
    bearing: str
    channel: str


@dataclass
class Classified:
    """Per-window results, kept for the plots and the report."""

    windows: Windows
    sync_amp: dict          # bearing -> |forward 1x| per window [m]
    detections: list        # per window: list of Detection
    f_ring: dict            # bearing -> ring speed per window [Hz]
    t_range: tuple
    phi: np.ndarray = None  # shaft angle on the uniform grid [rad]
    z: dict = None          # bearing -> whirl signal on the uniform grid [m]

    def amp_at(self, bearing: str, k: int, f: float) -> float:
        """Amplitude [m] of the forward component at f [Hz] in window k of a bearing's signal
        (1x removed), as in the classification."""
        resid, _, _ = remove_sync(self.windows, self.z[bearing], self.phi, np.array([k]))
        return tone_amplitude(self.windows, spectra(self.windows, resid)[0], f)


def classify_windows(run: RunData, opt: AnalysisOptions, chunk: int = 64) -> Classified | None:
    t = run.t
    arrays = [run.omega, run.phi]
    for b in run.bearings:
        arrays += [b.z, b.ring_omega, b.z_ring, b.z_journal_ring, b.eps_inner, b.eps_outer]
    if len(t) < 16 or not run.bearings:
        return None
    tu, arrays, dt = uniform(t, *arrays)
    omega, phi = arrays[0], arrays[1]
    speed_hz = omega / (2 * math.pi)
    win_s = opt.window_s or auto_window(tu, speed_hz)
    w = make_windows(tu, speed_hz, win_s, opt.overlap)
    if w is None:
        return None
    k_n = len(w.starts)
    sig = {b.name: arrays[2 + 6 * j: 8 + 6 * j] for j, b in enumerate(run.bearings)}
    sync_amp = {b.name: np.zeros(k_n) for b in run.bearings}
    f_ring = {}
    eps = {}
    for b in run.bearings:
        z, ring, zr, zjr, ei, eo = sig[b.name]
        if ring is not None:
            f_ring[b.name] = _whm(w, ring) / (2 * math.pi)
        eps[b.name] = (_whm(w, ei) if ei is not None else None, _whm(w, eo) if eo is not None else None)
    detections = []
    for c0 in range(0, k_n, chunk):
        rows = np.arange(c0, min(k_n, c0 + chunk))
        per = {}
        for b in run.bearings:
            z, ring, zr, zjr, ei, eo = sig[b.name]
            resid, a, _ = remove_sync(w, z, phi, rows)
            sync_amp[b.name][rows] = np.abs(a)
            d = {"resid": resid, "S": spectra(w, resid), "a": np.abs(a),
                 "f_ring": f_ring[b.name][rows] if b.name in f_ring else None,
                 "eps_i": eps[b.name][0][rows] if eps[b.name][0] is not None else None,
                 "eps_o": eps[b.name][1][rows] if eps[b.name][1] is not None else None,
                 "S_in": None, "S_out": None, "t0": tu[w.starts[rows]]}
            if zr is not None and zjr is not None:
                d["S_in"] = spectra(w, remove_sync(w, zjr, phi, rows)[0])
                d["S_out"] = spectra(w, remove_sync(w, zr, phi, rows)[0])
            per[b.name] = d
        for kk, k in enumerate(rows):
            fj = float(w.f_shaft[k])
            dets = []
            if fj > 0 and fj * w.T >= opt.min_revolutions:
                f_lo = max(opt.band[0] * fj, 2.0 * w.df)
                f_hi = opt.band[1] * fj - 1.5 * w.df
                for b in run.bearings:
                    d = per[b.name]
                    peaks, level = band_peaks(w, d["S"][kk], f_lo, f_hi)
                    floor = opt.floor_clearance * b.c_inner if b.c_inner else opt.floor_m
                    thr = max(opt.rel_threshold * d["a"][kk], floor)
                    used, first = set(), None
                    for f, amp, pk in peaks:
                        if amp < opt.hysteresis * thr or pk < opt.prominence * level:
                            continue
                        if first is not None and _is_combination(f, first, fj, 2.0 * w.df):
                            continue
                        kind = _attribute(run, b, d, per, kk, fj, f, w, opt, (f_lo, f_hi))
                        if kind is None or _group_of(kind) in used:
                            continue
                        used.add(_group_of(kind))
                        first = f if first is None else first
                        dets.append(Detection(kind, f, amp, amp >= thr, b.name, b.channel))
            detections.append(dets)
    return Classified(windows=w, sync_amp=sync_amp, detections=detections, f_ring=f_ring,
                      t_range=(float(tu[0]), float(tu[-1])), phi=phi,
                      z={b.name: sig[b.name][0] for b in run.bearings})


def _whm(w: Windows, x):
    return (_segments(w, x) * w.hann[None, :]).sum(axis=1) / w.hann.sum()


def _is_combination(f, f1, fj, tol) -> bool:
    """f is a combination m f1 + n fJ (|m| <= 3, |n| <= 2, not f1 itself) of the dominant
    sub-synchronous component f1 and the shaft speed fJ, within tol [Hz]: a product of the
    films' nonlinearity, not a second whirl (e.g. 2 f1 - fJ)."""
    for m in range(-3, 4):
        for n in range(-2, 3):
            if (m, n) in ((1, 0), (0, 0)):
                continue
            if abs(f - (m * f1 + n * fj)) <= tol:
                return True
    return False


def _attribute(run, b, d, per, kk, fj, f, w, opt, band):
    """Kind of a forward sub-synchronous peak at f [Hz] in (chunk row) kk of bearing b, or None."""
    # Total Instability: both films of this bearing near eps = 1, whirling at one frequency
    if d["eps_i"] is not None and d["eps_o"] is not None and \
            d["eps_i"][kk] >= opt.ti_eps and d["eps_o"][kk] >= opt.ti_eps:
        sync = True
        if d["S_in"] is not None:
            pi, _ = band_peaks(w, d["S_in"][kk], band[0], band[1], 1)
            po, _ = band_peaks(w, d["S_out"][kk], band[0], band[1], 1)
            sync = bool(pi and po and abs(pi[0][0] - f) <= opt.sync_bins * w.df
                        and abs(po[0][0] - f) <= opt.sync_bins * w.df)
        if sync:
            return "TotalInstability"
    if d["f_ring"] is None:
        return None
    fr = max(float(d["f_ring"][kk]), 0.0)
    r_in = f / (0.5 * (fj + fr))
    cand = []
    if opt.inner_tol[0] <= r_in <= opt.inner_tol[1]:
        cand.append((abs(math.log(r_in)), "inner"))
    if not b.fixed and fr > 0:
        r_out = f / (0.5 * fr)
        if opt.outer_tol[0] <= r_out <= opt.outer_tol[1]:
            cand.append((abs(math.log(r_out)), "outer"))
    if not cand:
        return None
    if min(cand)[1] == "outer":
        return "Sub3"
    return _inner_mode(run, b, per, kk, f, w)


def _inner_mode(run, b, per, kk, f, w):
    """Sub1 (conical) or Sub2 (translational) from the phase between this bearing's whirl and the
    other bearing's on the same rotor at frequency f: conical when Re(z_b conj(z_other)) < 0,
    i.e. the conical part (z_b - z_o)/2 is larger than the translational part (z_b + z_o)/2."""
    others = [o for o in run.bearings if o.rotor == b.rotor and o.name != b.name]
    if not others:
        return "Sub1"   # one bearing: the mode cannot be told from the bearings (docs/analysis.md)
    t0 = float(per[b.name]["t0"][kk])
    zb = dtft(w, per[b.name]["resid"][kk], f, t0)
    zs = [dtft(w, per[o.name]["resid"][kk], f, t0) for o in others]
    zo = max(zs, key=abs)
    return "Sub1" if (zb * np.conj(zo)).real < 0 else "Sub2"


def _edge(cl: Classified, members, amp, best, n0, side, max_steps=8) -> float:
    """Onset (side -1) or end (side +1) time of a range: where the component's amplitude, measured
    at its frequency in the windows around the range edge, crosses 1/sqrt(2) of its amplitude in the
    first (last) n0 windows of the range; linear between window centres (module docstring, 5)."""
    w = cl.windows
    t_c = w.t_c
    edge = members[0] if side < 0 else members[-1]
    inner = members[:n0] if side < 0 else members[-n0:]
    level = float(np.median(amp[inner])) / math.sqrt(2.0)
    dd = best[edge]
    cache = {}

    group = _group_of(dd.kind)
    member_set = set(members)

    def taken(k):
        """Window k holds another group's component near this frequency (e.g. the outer whirl
        that turns into Total Instability at almost the same frequency): not this one's."""
        return k not in member_set and any(
            _group_of(o.kind) != group and abs(o.f - dd.f) < 2.0 * _PEAK_HALF_BINS * w.df
            for o in cl.detections[k])

    def a(k):
        if k not in cache:
            cache[k] = amp[k] if (k in member_set and best[k] is not None) else cl.amp_at(dd.bearing, k, dd.f)
        return cache[k]

    k = edge
    if a(k) >= level:                  # walk outward while still above the level
        steps = 0
        while 0 <= k + side < len(t_c) and not taken(k + side) and a(k + side) >= level \
                and steps < max_steps:
            k += side
            steps += 1
        out_k = k + side
        if not 0 <= out_k < len(t_c) or steps >= max_steps:
            return float(t_c[k])
        if taken(out_k):               # handed over to the other component: halfway between
            return float(0.5 * (t_c[k] + t_c[out_k]))
        hi, lo = k, out_k
    else:                              # first (last) window weak: walk inward to the level
        steps = 0
        while 0 <= k - side < len(t_c) and a(k) < level and steps < max_steps:
            k -= side
            steps += 1
        if a(k) < level:
            return float(t_c[edge])
        hi, lo = k, k + side
    a_hi, a_lo = a(hi), a(lo)
    s = (a_hi - level) / (a_hi - a_lo) if a_hi > a_lo else 0.0
    return float(t_c[hi] + min(1.0, max(0.0, s)) * (t_c[lo] - t_c[hi]))


_GROUPS = (("inner", ("Sub1", "Sub2")), ("outer", ("Sub3",)), ("TotalInstability", ("TotalInstability",)))


def _group_of(kind):
    return next(g for g, ks in _GROUPS if kind in ks)


def build_ranges(run: RunData, cl: Classified, opt: AnalysisOptions) -> list[dict]:
    """Merge the per-window detections into speed ranges (module docstring, step 5)."""
    w = cl.windows
    k_n = len(w.starts)
    fj = w.f_shaft
    ranges = []
    for group, kinds in _GROUPS:
        amp = np.zeros(k_n)
        strong = np.zeros(k_n, dtype=bool)
        best = [None] * k_n
        for k, dets in enumerate(cl.detections):
            for dd in dets:
                if dd.kind in kinds:
                    strong[k] |= dd.strong
                    if dd.amp > amp[k]:
                        amp[k], best[k] = dd.amp, dd
        weak = amp > 0
        k = 0
        while k < k_n:
            if not strong[k]:
                k += 1
                continue
            k0 = k
            while k0 > 0 and weak[k0 - 1]:       # weak windows just before the first strong one
                k0 -= 1
            k1, gap, j = k, 0, k + 1
            while j < k_n:
                if weak[j]:
                    k1, gap = j, 0
                else:
                    gap += 1
                    if gap > opt.max_gap:
                        break
                j += 1
            members = [i for i in range(k0, k1 + 1) if weak[i]]
            if sum(strong[i] for i in members) >= opt.min_windows:
                ranges.extend(_split_by_kind(run, cl, members, amp, best, opt))
            k = k1 + 1
    # synchronous ranges: time not covered by any sub-synchronous range
    t_lo, t_hi = cl.t_range
    sub = sorted((r["onset_time_s"], r["end_time_s"]) for r in ranges)
    free, cur = [], t_lo
    for a, b in sub:
        if a > cur:
            free.append((cur, a))
        cur = max(cur, b)
    if cur < t_hi:
        free.append((cur, t_hi))
    sync_amp, which = _sync_track(cl, ranges)
    names = list(cl.sync_amp.keys())
    min_len = opt.min_windows * (w.t_c[1] - w.t_c[0] if k_n > 1 else w.T)
    for a, b in free:
        if b - a < min_len and (a, b) != (t_lo, t_hi):
            continue
        inside = np.nonzero((w.t_c >= a) & (w.t_c <= b) & np.isfinite(sync_amp))[0]
        if inside.size == 0:
            continue
        kk = inside[np.argmax(sync_amp[inside])]
        bname = names[which[kk]]
        bs = next(x for x in run.bearings if x.name == bname)
        f_med = float(np.median(fj[inside]))
        ranges.append({
            "kind": "synchronous", "onset_time_s": float(a), "end_time_s": float(b),
            "onset_speed_hz": _speed_at(run, a), "end_speed_hz": _speed_at(run, b),
            "frequency_hz": f_med, "frequency_ratio": 1.0,
            "amplitude_m": float(sync_amp[kk]), "channel": bs.channel, "bearing": bname})
    ranges.sort(key=lambda r: (r["onset_time_s"], KINDS.index(r["kind"])))
    return ranges


def _sync_track(cl: Classified, ranges):
    """Largest forward 1x amplitude over the bearings per window, and which bearing; NaN in the
    windows that contain the onset or end of a sub-synchronous range (a component switching on
    inside a window is not orthogonal to the 1x fit there and biases it)."""
    w = cl.windows
    A = np.vstack(list(cl.sync_amp.values()))
    amp, which = np.max(A, axis=0), np.argmax(A, axis=0)
    edge = np.zeros(len(amp), dtype=bool)
    for r in ranges:
        if r["kind"] != "synchronous":
            for te in (r["onset_time_s"], r["end_time_s"]):
                edge |= np.abs(w.t_c - te) < 0.5 * w.T
    if edge.all():
        return amp, which
    return np.where(edge, np.nan, amp), which


def _speed_at(run: RunData, t) -> float:
    return float(np.interp(t, run.t, run.speed_hz))


def _label_inner_segments(cl, members, amp, best, opt):
    """Sub1 and Sub2 are different limit cycles, reached by a bifurcation in which the whirl jumps
    from the conical to the translational mode (seed 002 sec. 1, step III), and so to another
    frequency.  The inner-whirl windows are therefore cut into segments where the frequency jumps
    by more than ``jump_rel`` (and one bin) from one window to the next; segments shorter than
    ``min_windows`` join the one before.  Each segment takes the mode that the amplitude-weighted
    majority of its first third (at least ``min_windows`` windows) shows.  Within one continuous
    frequency track the label stays, even where the bearings' phase drifts through 90 deg, as it
    does when the node of the mode moves across a bearing.  Relabels ``best[i].kind`` in place."""
    df = cl.windows.df
    segs = [[members[0]]]
    for a, b in zip(members[:-1], members[1:]):
        fa, fb = best[a].f, best[b].f
        if abs(fb - fa) > max(opt.jump_rel * fa, df):
            segs.append([b])
        else:
            segs[-1].append(b)
    merged = []
    for sg in segs:
        if merged and len(sg) < opt.min_windows:
            merged[-1].extend(sg)
        else:
            merged.append(sg)
    if len(merged) > 1 and len(merged[0]) < opt.min_windows:
        merged[1] = merged[0] + merged[1]
        del merged[0]
    for sg in merged:
        head = sg[:max(opt.min_windows, len(sg) // 3)]
        vote = sum(amp[i] * (1.0 if best[i].kind == "Sub2" else -1.0) for i in head)
        label = "Sub2" if vote > 0 else "Sub1"
        for i in sg:
            best[i].kind = label


def _split_by_kind(run, cl, members, amp, best, opt):
    """One merged range of a group as ranges of one kind each (inner whirl: Sub1/Sub2 by mode).
    Runs of windows of one kind shorter than ``min_windows`` join their longer neighbour."""
    if any(best[i].kind in ("Sub1", "Sub2") for i in members):
        _label_inner_segments(cl, members, amp, best, opt)
    runs = []
    for i in members:
        if runs and runs[-1][0] == best[i].kind:
            runs[-1][1].append(i)
        else:
            runs.append([best[i].kind, [i]])
    while len(runs) > 1:
        j = min(range(len(runs)), key=lambda q: len(runs[q][1]))
        if len(runs[j][1]) >= opt.min_windows:
            break
        if j == 0:
            nb = 1
        elif j == len(runs) - 1:
            nb = j - 1
        else:
            nb = j - 1 if len(runs[j - 1][1]) >= len(runs[j + 1][1]) else j + 1
        runs[nb][1] = sorted(runs[nb][1] + runs[j][1])
        del runs[j]
        merged = []                      # neighbours of the same kind become one run
        for r in runs:
            if merged and merged[-1][0] == r[0]:
                merged[-1][1] = sorted(merged[-1][1] + r[1])
            else:
                merged.append(r)
        runs = merged
    w = cl.windows
    n0 = max(1, min(opt.min_windows, len(members)))
    on = _edge(cl, members, amp, best, n0, -1)
    off = _edge(cl, members, amp, best, n0, +1)
    out = []
    for q, (kind, idx) in enumerate(runs):
        t_on = on if q == 0 else 0.5 * (w.t_c[runs[q - 1][1][-1]] + w.t_c[idx[0]])
        t_off = off if q == len(runs) - 1 else 0.5 * (w.t_c[idx[-1]] + w.t_c[runs[q + 1][1][0]])
        out.append(_range_dict(run, cl, kind, float(t_on), float(t_off), idx, amp, best))
    return out


def _range_dict(run, cl, kind, on, off, members, amp, best):
    w = cl.windows
    freqs = np.array([best[i].f for i in members])
    ratio = freqs / w.f_shaft[members]
    kmax = members[int(np.argmax(amp[members]))]
    weight = {}
    for i in members:
        weight[best[i].bearing] = weight.get(best[i].bearing, 0.0) + amp[i]
    bname = max(weight, key=weight.get)
    bs = next(x for x in run.bearings if x.name == bname)
    return {"kind": kind, "onset_time_s": on, "end_time_s": off,
            "onset_speed_hz": _speed_at(run, on), "end_speed_hz": _speed_at(run, off),
            "frequency_hz": float(np.median(freqs)), "frequency_ratio": float(np.median(ratio)),
            "amplitude_m": float(amp[kmax]), "channel": bs.channel, "bearing": bname}


# ----------------------------------------------------------------------------------- responses

def _finite(x):
    x = float(x)
    return x if math.isfinite(x) else None


def responses(run: RunData, ranges, cl: Classified | None) -> dict:
    out = {}
    for kind in SUB_KINDS:
        rs = [r for r in ranges if r["kind"] == kind]
        out[f"{kind}.amplitude_m"] = float(max((r["amplitude_m"] for r in rs), default=0.0))
        out[f"{kind}.duration_s"] = float(sum(r["end_time_s"] - r["onset_time_s"] for r in rs))
        out[f"{kind}.onset_speed_hz"] = rs[0]["onset_speed_hz"] if rs else None
        out[f"{kind}.end_speed_hz"] = max(rs, key=lambda r: r["end_time_s"])["end_speed_hz"] if rs else None
    if cl is not None and cl.sync_amp:
        out["synchronous.amplitude_m"] = float(np.nanmax(_sync_track(cl, ranges)[0]))
    r = run.results
    names = run.channels
    meta_b = (run.info.get("metadata", {}) or {}).get("bearings", {}) or {}
    comps = (run.info.get("metadata", {}) or {}).get("components", {}) or {}
    eps_all, h_all = [], []
    for b in meta_b:
        fixed = bool(_param(comps, b, "ring.fixed"))
        for film in ("inner", "outer"):
            if film == "outer" and fixed:
                continue          # a fixed ring has no outer film
            if f"{b}.{film}.eps" in names:
                v = float(np.max(r[f"{b}.{film}.eps"]))
                out[f"eps_max.{b}.{film}"] = v
                eps_all.append(v)
            if f"{b}.{film}.h_min" in names:
                v = float(np.min(r[f"{b}.{film}.h_min"]))
                out[f"h_min_m.{b}.{film}"] = v
                h_all.append(v)
    if eps_all:
        out["eps_max"] = max(eps_all)
    if h_all:
        out["h_min_m"] = min(h_all)
    t = run.t
    last = t >= t[0] + 0.9 * (t[-1] - t[0])
    for b in meta_b:
        fixed = bool(_param(comps, b, "ring.fixed"))
        if f"{b}.ring.speed_ratio" in names:
            out[f"ring_speed_ratio.{b}"] = float(np.mean(r[f"{b}.ring.speed_ratio"][last]))
        elif fixed:
            out[f"ring_speed_ratio.{b}"] = 0.0
        elif f"{b}.ring.omega" in names:
            om = run.omega[last]
            ok = np.abs(om) > 0
            if ok.any():
                out[f"ring_speed_ratio.{b}"] = float(np.mean(r[f"{b}.ring.omega"][last][ok] / om[ok]))
    pl = [b for b in meta_b if f"{b}.power_loss" in names]
    if pl:
        tot = np.zeros(len(r))
        for b in pl:
            p = np.asarray(r[f"{b}.power_loss"], dtype=float)
            out[f"power_loss_max_W.{b}"] = float(np.max(p))
            out[f"power_loss_mean_W.{b}"] = _time_mean(t, p)
            tot += p
        out["power_loss_max_W"] = float(np.max(tot))
        out["power_loss_mean_W"] = _time_mean(t, tot)
    return {k: (_finite(v) if isinstance(v, float) else v) for k, v in out.items()}


def _time_mean(t, x) -> float:
    if len(t) < 2 or t[-1] <= t[0]:
        return float(np.mean(x))
    return float(np.trapezoid(x, t) / (t[-1] - t[0])) if hasattr(np, "trapezoid") else \
        float(np.trapz(x, t) / (t[-1] - t[0]))


# ----------------------------------------------------------------------------------- public API

def run_analysis(results_dir, **options):
    """Full analysis: (contract dict, RunData, Classified or None, notes)."""
    opt = options_from(**options)
    run = load_run(results_dir)
    notes = list(run.notes)
    if run.info["status"] != "completed":
        notes.append(f"run status is {run.info['status']}"
                     + (f" ({run.info['message']})" if run.info.get("message") else "")
                     + ": analysed up to its last recorded row")
    cl = classify_windows(run, opt)
    if cl is None:
        if run.bearings:
            notes.append(f"record too short for one analysis window ({len(run.t)} rows, "
                         f"{run.t[-1] - run.t[0]:.3g} s): no speed ranges")
        ranges = []
    else:
        ranges = build_ranges(run, cl, opt)
        w = cl.windows
        n_ok = int(np.sum(w.f_shaft * w.T >= opt.min_revolutions))
        if n_ok < len(w.starts):
            notes.append(f"{len(w.starts) - n_ok} of {len(w.starts)} windows ({w.T * 1e3:.3g} ms) hold fewer "
                         f"than {opt.min_revolutions:g} shaft revolutions (below "
                         f"{opt.min_revolutions / w.T:.0f} Hz) and were not searched for "
                         "sub-synchronous whirl")
    md = run.info.get("metadata", {}) or {}
    sp = run.speed_hz
    result = {
        "format": FORMAT,
        "results": str(run.path.resolve()),
        "title": md.get("title") or "",
        "status": run.info["status"],
        "shaft_speed_channel": run.speed_channel,
        "speed_range_hz": [float(np.min(sp)), float(np.max(sp))],
        "ranges": ranges,
        "responses": responses(run, ranges, cl),
    }
    return result, run, cl, notes


def analyze(results_dir, **options) -> dict:
    """The analysis of a run (contract "frb-cosim analysis 1", docs/analysis.md)."""
    return run_analysis(results_dir, **options)[0]


def write_analysis(results_dir, json_path=None, **options) -> Path:
    """Analyse and write RESULTS_DIR/analysis.json (or ``json_path``); returns the path."""
    result = analyze(results_dir, **options)
    path = Path(json_path) if json_path else results_path(results_dir).parent / ANALYSIS_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2, allow_nan=False) + "\n")
    return path


def format_table(result: dict) -> str:
    """A short text table of the ranges."""
    lines = [f"{result['title'] or '(untitled)'}  [{result['status']}]  shaft speed "
             f"{result['speed_range_hz'][0]:.0f} ... {result['speed_range_hz'][1]:.0f} Hz"]
    hdr = f"{'kind':<17}{'t on [s]':>9}{'t end [s]':>10}{'on [Hz]':>9}{'end [Hz]':>9}" \
          f"{'f [Hz]':>9}{'f/fJ':>7}{'amp [um]':>10}  bearing"
    lines.append(hdr)
    for r in result["ranges"]:
        lines.append(f"{r['kind']:<17}{r['onset_time_s']:>9.3f}{r['end_time_s']:>10.3f}"
                     f"{r['onset_speed_hz']:>9.0f}{r['end_speed_hz']:>9.0f}{r['frequency_hz']:>9.1f}"
                     f"{r['frequency_ratio']:>7.3f}{1e6 * r['amplitude_m']:>10.3f}  {r['bearing']}")
    if not result["ranges"]:
        lines.append("(no speed ranges)")
    return "\n".join(lines)
