"""Published design-chart data used to check (and to overlay on) our charts."""

#: Raimondi & Boyd (1958), ASLE Trans. 1, "A solution for the finite journal bearing and its
#: application to analysis and design", full (360 deg) bearings, as tabulated in standard
#: machine-design texts: (B/D, eps, Sommerfeld number S, friction variable (R/C) f).
RAIMONDI_BOYD = [
    (1.0, 0.1, 1.33, 26.4), (1.0, 0.2, 0.631, 12.8), (1.0, 0.4, 0.264, 5.79),
    (1.0, 0.6, 0.121, 3.22), (1.0, 0.8, 0.0446, 1.70), (1.0, 0.9, 0.0188, 1.05),
    (1.0, 0.97, 0.00474, 0.514),
    (0.5, 0.1, 4.31, 85.6), (0.5, 0.2, 2.03, 40.9), (0.5, 0.4, 0.779, 17.0),
    (0.5, 0.6, 0.319, 8.10), (0.5, 0.8, 0.0923, 3.26), (0.5, 0.9, 0.0313, 1.60),
    (0.5, 0.97, 0.00609, 0.610),
    (0.25, 0.1, 16.2, 322.0), (0.25, 0.2, 7.57, 153.0), (0.25, 0.4, 2.83, 61.1),
    (0.25, 0.6, 1.07, 26.7), (0.25, 0.8, 0.261, 8.80), (0.25, 0.9, 0.0736, 3.50),
    (0.25, 0.97, 0.0101, 0.922),
]

#: Raimondi & Boyd (1958), the same source and table, full bearing B/D = 1: (B/D, eps, attitude
#: angle phi [deg], P/pmax = unit load / maximum film pressure).  Drawn on the attitude and
#: pressure panels of ``frb-cosim chart --plot``; tests/test_design_chart.py compares.
RAIMONDI_BOYD_ATTITUDE = [
    (1.0, 0.1, 79.50, 0.540), (1.0, 0.2, 74.02, 0.529), (1.0, 0.4, 63.10, 0.484),
    (1.0, 0.6, 50.58, 0.415), (1.0, 0.8, 36.24, 0.313), (1.0, 0.9, 26.45, 0.247),
    (1.0, 0.97, 15.47, 0.152),
]
