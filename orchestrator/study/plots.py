"""Plots of a study analysis (PNG; matplotlib Figures without pyplot, the backend untouched).

* ``sensitivity.png``: the redundancy-analysis sensitivity in percent per variable ([Koutsovasilis]
  Fig. 3 and 5), next to the per-response shares |b_ij| / sum_k |b_ik| as a heat map;
* ``response_surface_<response>.png``: the fitted surface over the two most influential
  variables (the others at the middle of their range), the runs on it, and fitted against
  simulated values with R^2 and Q^2 ([Koutsovasilis] Fig. 4);
* ``som_component_planes.png``: the component plane of every parameter and response and the
  U-matrix of the self-organizing map, runs marked at their best matching units ([Koutsovasilis] Fig. 6).
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from orchestrator.analysis.units import response_display


def _subplots(nrows=1, ncols=1, *, figsize=None, squeeze=True, gridspec_kw=None):
    """A plain Figure and its axes (no pyplot: no backend switch, no figure registry)."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, squeeze=squeeze, gridspec_kw=gridspec_kw)


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    return path


def _display(name: str):
    """(factor, axis label) of a response in engineering units (docs/plots.md: lengths in um)."""
    readable, factor, unit = response_display(name, 1.0)
    if readable == name:                     # not one of the analysis' responses: its unit is unknown
        return 1.0, name
    return (factor if factor is not None else 1.0), f"{name} [{unit}]"


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.\-]+", "_", name)


def sensitivity_plot(sens: dict, path, title: str = "") -> Path:
    variables = sens["variables"]
    order = sorted(range(len(variables)), key=lambda j: -sens["percent"][variables[j]])
    names = [variables[j] for j in order]
    pct = [sens["percent"][n] for n in names]
    resp = sens["responses"]
    fig, axes = _subplots(1, 2, figsize=(12, max(3.0, 0.45 * len(names) + 1.5)),
                             gridspec_kw={"width_ratios": [1, max(1.0, 0.35 * len(resp))]})
    ax = axes[0]
    y = np.arange(len(names))
    ax.barh(y, pct, color="tab:blue")
    for yi, p in zip(y, pct):
        ax.text(p, yi, f" {p:.0f} %", va="center", fontsize=8)
    ax.set_yticks(y, names, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("sensitivity over all responses [%]")
    ax.set_xlim(0, max(pct + [1.0]) * 1.2)
    ax.set_title(f"redundancy analysis ([Koutsovasilis] A.1), {sens['n_runs']} runs", fontsize=9)
    ax = axes[1]
    M = np.array([[sens["percent_by_response"][r][n] for r in resp] for n in names])
    im = ax.imshow(M, aspect="auto", cmap="viridis", vmin=0, vmax=100)
    ax.set_xticks(range(len(resp)), resp, rotation=60, ha="right", fontsize=7)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    ax.set_title("share per response [%]", fontsize=9)
    fig.colorbar(im, ax=ax, fraction=0.05)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, Path(path))


def response_surface_plots(fits: dict, sens: dict | None, meta: dict, out_dir) -> list[Path]:
    """One figure per fitted response; axes in physical parameter values."""
    from orchestrator.study.response_surface import predict

    data = fits["_data"]
    v, r, names, resp = data["v"], data["r"], data["variables"], data["responses"]
    m = len(names)
    files = []
    for i, name in enumerate(resp):
        f = fits.get(name)
        if f is None or "error" in f:
            continue
        if sens is not None and name in sens.get("percent_by_response", {}):
            share = sens["percent_by_response"][name]
            pair = sorted(range(m), key=lambda j: -share.get(names[j], 0.0))[:2]
        else:
            pair = list(range(min(2, m)))
        fig, axes = _subplots(1, 2, figsize=(11, 4.5))
        k_disp, lab = _display(name)
        ax = axes[0]
        if len(pair) == 2:
            a, b = pair
            g = np.linspace(0, 1, 41)
            A, Bm = np.meshgrid(g, g)
            grid = np.full((A.size, m), 0.5)
            grid[:, a], grid[:, b] = A.ravel(), Bm.ravel()
            Z = k_disp * predict(f, grid).reshape(A.shape)
            xa, xb = _physical(A, names[a], meta), _physical(Bm, names[b], meta)
            cs = ax.contourf(xa, xb, Z, levels=20, cmap="viridis")
            fig.colorbar(cs, ax=ax, label=lab)
            sc = ax.scatter(_physical(v[:, a], names[a], meta), _physical(v[:, b], names[b], meta), c=k_disp * r[:, i],
                            cmap="viridis", vmin=Z.min(), vmax=Z.max(), edgecolors="k", s=30)
            del sc
            ax.set_xlabel(names[a], fontsize=8)
            ax.set_ylabel(names[b], fontsize=8)
            others = "; other variables at mid-range" if m > 2 else ""
            ax.set_title(f"{f['degree']} response surface{others}", fontsize=9)
            if meta.get("scales", {}).get(names[a]) == "log":
                ax.set_xscale("log")
            if meta.get("scales", {}).get(names[b]) == "log":
                ax.set_yscale("log")
        else:
            a = pair[0]
            g = np.linspace(0, 1, 101)[:, None]
            ax.plot(_physical(g[:, 0], names[a], meta), k_disp * predict(f, g), "-")
            ax.plot(_physical(v[:, a], names[a], meta), k_disp * r[:, i], "o")
            ax.set_xlabel(names[a], fontsize=8)
            ax.set_ylabel(lab)
        ax = axes[1]
        fitted = k_disp * predict(f, v)
        sim = k_disp * r[:, i]
        ax.plot(sim, fitted, "o")
        lim = [min(sim.min(), fitted.min()), max(sim.max(), fitted.max())]
        ax.plot(lim, lim, "k--", lw=0.8)
        q2 = "n/a" if not math.isfinite(f["q2"]) else f"{f['q2']:.3f}"
        r2 = "n/a" if not math.isfinite(f["r2"]) else f"{f['r2']:.3f}"
        ax.set_title(f"R^2 = {r2}, leave-one-out Q^2 = {q2}, {f['n_runs']} runs", fontsize=9)
        ax.set_xlabel(f"simulated {lab}")
        ax.set_ylabel(f"response surface {lab}")
        ax.ticklabel_format(useOffset=False)
        fig.tight_layout()
        files.append(_save(fig, Path(out_dir) / f"response_surface_{_safe(name)}.png"))
    return files


def _physical(u, name, meta):
    lo, hi = meta["bounds"][name]
    u = np.asarray(u, dtype=float)
    if meta.get("scales", {}).get(name) == "log":
        return np.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))
    return lo + u * (hi - lo)


def som_plot(result: dict, path, title: str = "") -> Path:
    names = list(result["parameters"]) + list(result["responses"])
    n = len(names) + 1
    ncol = min(4, n)
    nrow = int(math.ceil(n / ncol))
    fig, axes = _subplots(nrow, ncol, figsize=(3.3 * ncol, 2.9 * nrow), squeeze=False)
    bm = np.array(list(result["bmus"].values()))
    for k, name in enumerate(names + ["U-matrix"]):
        ax = axes[k // ncol][k % ncol]
        plane = result["u_matrix"] if name == "U-matrix" else result["planes"][name]
        im = ax.imshow(np.asarray(plane), cmap="gray_r" if name == "U-matrix" else "viridis", origin="lower")
        fig.colorbar(im, ax=ax, fraction=0.046)
        if name == "U-matrix" and len(bm):
            ax.plot(bm[:, 1], bm[:, 0], "o", mfc="none", mec="tab:red", ms=5)
        kind = "" if name == "U-matrix" else (" (parameter)" if name in result["parameters"] else " (response)")
        ax.set_title(name + kind, fontsize=7)
        ax.set_xticks([])
        ax.set_yticks([])
    for k in range(n, nrow * ncol):
        axes[k // ncol][k % ncol].axis("off")
    fig.suptitle((title + ": " if title else "") + f"SOM component planes ({result['shape'][0]} x "
                 f"{result['shape'][1]} units, {result['n_runs']} runs; [Koutsovasilis] A.2)", fontsize=9)
    fig.tight_layout()
    return _save(fig, Path(path))
