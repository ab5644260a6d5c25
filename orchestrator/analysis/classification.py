"""Classification of a run-up into synchronous and sub-synchronous speed ranges.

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
4. Attribution ([Schweizer] App. A.2): inner-film whirl near 0.5 (omega_J + omega_R), outer-film
   whirl near 0.5 omega_R (ring speed from <bearing>.ring.omega; a fixed ring has omega_R = 0, so
   plain-bearing oil whirl is near 0.5 omega_J, [Schweizer] App. C.1).  Inner whirl is Sub1 when it
   excites the conical mode, Sub2 for the translational mode: the conical part (z_2 - z_1)/2 of
   the two bearings' whirl at that frequency is larger than the translational part (z_1 + z_2)/2,
   i.e. their phase differs by more than 90 deg; the label is decided per segment of an inner
   whirl range between frequency jumps (the Sub1 -> Sub2 bifurcation), by the majority of the
   segment's first third.  Outer whirl is Sub3.  Total Instability
   ([Schweizer] sec. 3, App. C.2.2): a sub-synchronous component with the inner and outer film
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

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from orchestrator.analysis.options import KINDS, AnalysisOptions
from orchestrator.analysis.run_data import RunData
from orchestrator.analysis.spectra import (PEAK_HALF_BINS, Windows, auto_window, band_peaks, dtft,
                                           make_windows, remove_sync, segments, spectra, tone_amplitude,
                                           uniform)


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
    return (segments(w, x) * w.hann[None, :]).sum(axis=1) / w.hann.sum()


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
            _group_of(o.kind) != group and abs(o.f - dd.f) < 2.0 * PEAK_HALF_BINS * w.df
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
    sync_amp, which = sync_track(cl, ranges)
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


def sync_track(cl: Classified, ranges):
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
    from the conical to the translational mode ([Schweizer] sec. 1, step III), and so to another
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

def finite_or_none(x):
    x = float(x)
    return x if math.isfinite(x) else None
