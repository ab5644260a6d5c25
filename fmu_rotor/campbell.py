"""Campbell diagram: damped natural frequencies and whirl over shaft speed.

``campbell_data`` runs :func:`.modal.modal_analysis` on a speed grid (rad/s)
and follows the first ``n_modes`` modes of the lowest speed (rising natural
frequency there) across the grid by the MAC of their mode shapes
(:mod:`.mode_tracking`): column k is one physical mode at every speed, and a
branch is not dropped when modes of other branches fall below it (sorting each
speed and keeping the first ``n_modes`` cut a forward branch of the default
rotor off near 130 000 rpm, where a falling backward mode overtook it).
``plot_campbell`` draws one line per tracked mode, forward whirl as filled
dots, backward whirl as open squares, and the synchronous 1x line; it builds a
matplotlib Figure without pyplot (the process backend is not touched).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .modal import linear_model, modal_analysis
from .mode_tracking import track_modes
from .rotor_file import RotorDefinition


@dataclass
class CampbellData:
    speeds_rad_s: np.ndarray  # (n_speeds,)
    frequency_hz: np.ndarray  # (n_speeds, n_modes), NaN where a mode is missing
    log_dec: np.ndarray  # (n_speeds, n_modes)
    whirl: list  # n_speeds lists of "forward"/"backward"


def campbell_data(definition: RotorDefinition, speeds, n_modes: int = 8) -> CampbellData:
    speeds = np.asarray(speeds, dtype=float).ravel()
    if speeds.size == 0 or not np.all(np.isfinite(speeds)):
        raise ValueError("Campbell diagram needs a non-empty list of finite speeds (rad/s)")
    if isinstance(n_modes, bool) or not isinstance(n_modes, int) or n_modes < 1:
        raise ValueError(f"number of modes must be a positive integer, got {n_modes!r}")
    if np.any(np.diff(speeds) <= 0.0):
        raise ValueError("Campbell diagram speeds (rad/s) must rise strictly")
    model = linear_model(definition)
    pools = [modal_analysis(model, float(s)) for s in speeds]
    index, _ = track_modes([np.column_stack([m.shape.ravel() for m in ms]) if ms else np.zeros((1, 0))
                            for ms in pools],
                           [np.array([m.eigenvalue for m in ms]) for ms in pools], n_modes)
    f = np.full((speeds.size, n_modes), np.nan)
    ld = np.full((speeds.size, n_modes), np.nan)
    wh = []
    for i in range(speeds.size):
        row = []
        for k in range(n_modes):
            c = index[i, k]
            if c < 0:
                continue
            m = pools[i][c]
            f[i, k] = m.frequency_hz
            ld[i, k] = m.log_dec
            row.append(m.whirl)
        wh.append(row)
    return CampbellData(speeds, f, ld, wh)


def plot_campbell(data: CampbellData, path, title: str = ""):
    """Write the Campbell diagram to ``path`` (format from the extension, e.g. .png, .pdf)."""
    from matplotlib.figure import Figure

    s_rpm = data.speeds_rad_s * 60.0 / (2.0 * math.pi)
    fig = Figure(figsize=(7, 5), layout="constrained")
    ax = fig.subplots()
    f = data.frequency_hz
    for k in range(f.shape[1]):
        fwd = np.array([len(w) > k and w[k] == "forward" for w in data.whirl])
        ax.plot(s_rpm, f[:, k], "-", color=f"C{k % 10}", lw=1.0)
        ax.plot(s_rpm[fwd], f[fwd, k], "o", ms=3, color=f"C{k % 10}")
        ax.plot(s_rpm[~fwd], f[~fwd, k], "s", ms=3, mfc="none", color=f"C{k % 10}")
    ax.plot([], [], "ko", ms=3, label="forward whirl")
    ax.plot([], [], "ks", ms=3, mfc="none", label="backward whirl")
    ax.plot(s_rpm, data.speeds_rad_s / (2.0 * math.pi), "k:", lw=1.0, label="1x")
    ax.set_xlabel("shaft speed [rpm]")
    ax.set_ylabel("damped natural frequency [Hz]")
    ax.set_title(title or "Campbell diagram")
    top = np.nanmax(data.frequency_hz) if np.isfinite(data.frequency_hz).any() else 1.0
    ax.set_ylim(0.0, 1.05 * top)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path)
