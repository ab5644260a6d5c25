"""Design charts of a plain 360 deg journal bearing (Raimondi & Boyd style).

A journal held at eccentricity ratio eps rotates steadily at omega; the bushing is fixed
(eps_dot = 0, delta_dot = 0, so omega_eff = omega).  With the load W balancing the film
force, P = W / (B D) and N = omega / (2 pi) [rev/s]:

* Sommerfeld number  S = eta N (R/C)^2 / P;
* attitude angle     between the load line and the line of centres [deg];
* friction variable  (R/C) f with f = |T_journal| / (R W);
* ``p_ratio``        P / p_max, ``h_min_over_c`` = 1 - eps.

All of them are dimensionless and independent of eta, omega and the size of the bearing;
they are computed through the same film code as the FMU uses (nominal D = 1 m).
"""
from __future__ import annotations

import math

import numpy as np

from .forces import Film, FilmGeometry
from .reference_charts import RAIMONDI_BOYD
from .reynolds_grid import GridSpec
from .reynolds_solver import solve_film

_NOMINAL_OMEGA = 100.0     # rad/s; the chart does not depend on it
_NOMINAL_ETA = 0.01        # Pa s


def chart_point(b_over_d: float, eps: float, source: str = "table", table=None,
                grid: GridSpec | None = None) -> dict:
    """One chart entry. ``source`` is ``table`` (shipped database), ``direct`` (solve the
    Reynolds equation now) or ``short`` (analytic short bearing)."""
    if not (math.isfinite(eps) and 0.0 < eps < 1.0):
        raise ValueError(f"chart eccentricity ratio must be in (0, 1), got {eps}")
    if not (math.isfinite(b_over_d) and b_over_d > 0.0):
        raise ValueError(f"B/D must be positive, got {b_over_d}")
    geo = FilmGeometry(diameter=1.0, width=b_over_d, clearance=1e-3, eta=_NOMINAL_ETA)
    radius, c = 0.5 * geo.diameter, geo.clearance
    if source == "direct":
        sol = solve_film(b_over_d, eps, 0.5 * math.pi, grid)
        from .kinematics import couette_torque, force_scale
        v = 0.5 * eps * _NOMINAL_OMEGA
        scale = force_scale(geo.eta, v, geo.diameter, geo.width, c)
        fr, ft = scale * sol.force_r, scale * sol.force_t
        tj = couette_torque(geo.eta, geo.diameter, geo.width, c, eps, _NOMINAL_OMEGA, 0.0) \
            - 0.5 * eps * c * ft
        psi = 2 * c / geo.diameter
        p_max = geo.eta * v * sol.p_max / psi**2
    elif source in ("table", "short"):
        film = Film(geo, "finite" if source == "table" else "short", table)
        r = film.state(eps, 0.0, _NOMINAL_OMEGA, 0.0, 0.0)
        fr, ft, tj, p_max = r.force_r, r.force_t, r.torque_journal, r.p_max
    else:
        raise ValueError(f"chart source must be 'table', 'direct' or 'short', got {source!r}")
    load = math.hypot(fr, ft)
    p_unit = load / (geo.width * geo.diameter)
    n_rev = _NOMINAL_OMEGA / (2.0 * math.pi)
    sommerfeld = geo.eta * n_rev * (radius / c) ** 2 / p_unit
    # the load is -F; angle from the load line to the line of centres (e_r)
    attitude = math.degrees(math.atan2(ft, -fr))
    friction = abs(tj) / (radius * load)
    return {"b_over_d": b_over_d, "eps": eps, "sommerfeld": sommerfeld,
            "attitude_deg": attitude, "friction_variable": radius / c * friction,
            "p_ratio": p_unit / p_max, "h_min_over_c": 1.0 - eps}


def chart(b_over_d_values, eps_values, source: str = "table", table=None) -> list[dict]:
    return [chart_point(float(b), float(e), source, table) for b in b_over_d_values
            for e in eps_values]


def chart_figure(b_over_d_values, eps_marks, source: str = "table", table=None):
    """Sommerfeld number, attitude angle, friction variable and P/pmax against eps, with the
    Raimondi & Boyd values (black crosses) on every panel that has them; a matplotlib Figure
    (no pyplot: the caller's backend is untouched)."""
    from matplotlib.figure import Figure

    from .reference_charts import RAIMONDI_BOYD_ATTITUDE

    eps_line = np.linspace(0.02, 0.98, 60)
    fig = Figure(figsize=(15, 4.2), layout="constrained")
    axes = fig.subplots(1, 4)
    keys = ("sommerfeld", "attitude_deg", "friction_variable", "p_ratio")
    for b in b_over_d_values:
        rows = chart([b], eps_line, source, table)
        marks = chart([b], eps_marks, source, table)
        for ax, key in zip(axes, keys):
            line, = ax.plot(eps_line, [r[key] for r in rows], label=f"B/D = {b:g}")
            ax.plot(eps_marks, [r[key] for r in marks], "o", color=line.get_color())
        pub = [row for row in RAIMONDI_BOYD if abs(row[0] - b) < 1e-9]
        if pub:
            axes[0].plot([r[1] for r in pub], [r[2] for r in pub], "kx")
            axes[2].plot([r[1] for r in pub], [r[3] for r in pub], "kx")
        pub = [row for row in RAIMONDI_BOYD_ATTITUDE if abs(row[0] - b) < 1e-9]
        if pub:
            axes[1].plot([r[1] for r in pub], [r[2] for r in pub], "kx")
            axes[3].plot([r[1] for r in pub], [r[3] for r in pub], "kx")
    axes[0].set_yscale("log")
    axes[2].set_yscale("log")
    for ax, title, ylabel in zip(axes, ("Sommerfeld number", "attitude angle", "friction variable",
                                        "unit load / peak film pressure"),
                                 ("S [-]", "attitude angle [deg]", "(R/C) f [-]", "P / p_max [-]")):
        ax.set_xlabel("eccentricity ratio eps [-]")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.set_xlim(0, 1)
        ax.grid(True, which="both", alpha=0.3)
    axes[1].set_ylim(0, 90)
    axes[3].set_ylim(0, 0.6)
    axes[0].plot([], [], "kx", label="Raimondi & Boyd 1958\n(attitude, P/pmax: B/D = 1)")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Plain 360 deg journal bearing, Swift-Stieber cavitation ({source})")
    return fig


def plot_chart(b_over_d_values, eps_marks, path, source: str = "table", table=None) -> None:
    """:func:`chart_figure` written to ``path`` (format from the extension, e.g. .png, .pdf)."""
    chart_figure(b_over_d_values, eps_marks, source, table).savefig(path)
