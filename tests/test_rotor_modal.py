"""Modal analysis details: structural damping against closed forms, whirl conventions."""
import dataclasses
import math

import numpy as np
import pytest

from fmu_rotor.campbell import campbell_data
from fmu_rotor.modal import modal_analysis
from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE, Damping, load_rotor_file


@pytest.fixture(scope="module")
def turbo():
    return load_rotor_file(DEFAULT_ROTOR_FILE)


def _free_free(d, damping):
    bearings = tuple(dataclasses.replace(b, kxx=0.0, kyy=0.0, cxx=0.0, cyy=0.0) for b in d.bearings)
    return dataclasses.replace(d, bearings=bearings, damping=damping)


def test_modal_damping_ratio_of_free_free_modes(turbo):
    zeta = 0.03
    modes = modal_analysis(_free_free(turbo, Damping("modal", ratio=zeta)), 0.0, 6)
    for m in modes:
        assert m.log_dec == pytest.approx(2 * math.pi * zeta / math.sqrt(1 - zeta**2), rel=1e-6)


@pytest.mark.slow
def test_rayleigh_damping_ratio(turbo):
    alpha, beta = 20.0, 2e-6
    und = modal_analysis(_free_free(turbo, Damping()), 0.0, 6)
    dam = modal_analysis(_free_free(turbo, Damping("rayleigh", alpha=alpha, beta=beta)), 0.0, 6)
    for u, m in zip(und, dam):
        w = 2 * math.pi * u.frequency_hz
        z = alpha / (2 * w) + beta * w / 2
        assert m.log_dec == pytest.approx(2 * math.pi * z / math.sqrt(1 - z**2), rel=1e-6)
        assert m.frequency_hz == pytest.approx(u.frequency_hz * math.sqrt(1 - z**2), rel=1e-6)
    assert und[0].frequency_hz > 100.0  # rigid-body modes of the free rotor are not reported


@pytest.mark.slow
def test_whirl_direction_follows_spin_sense(turbo):
    pos = modal_analysis(turbo, 20000.0, 6)
    neg = modal_analysis(turbo, -20000.0, 6)
    for p, n in zip(pos, neg):
        assert n.frequency_hz == pytest.approx(p.frequency_hz, rel=1e-9)
        assert n.whirl == p.whirl
    # forward modes stiffen with speed (gyroscopic effect of the overhung wheels)
    rest = modal_analysis(turbo, 0.0, 6)
    fwd = [m for m in pos if m.whirl == "forward"]
    bwd = [m for m in pos if m.whirl == "backward"]
    assert fwd[0].frequency_hz > rest[0].frequency_hz > bwd[0].frequency_hz


def test_forward_mode_orbit_turns_with_the_shaft(turbo):
    m = [x for x in modal_analysis(turbo, 20000.0, 6) if x.whirl == "forward"][0]
    # follow the nose orbit over a quarter period: the angle increases (x toward y)
    X, Y = m.shape[0, 0], m.shape[0, 1]
    w = 2 * math.pi * m.frequency_hz
    t = np.linspace(0.0, 0.25 / m.frequency_hz, 5)
    x = np.real(X * np.exp(1j * w * t))
    y = np.real(Y * np.exp(1j * w * t))
    ang = np.unwrap(np.arctan2(y, x))
    assert np.all(np.diff(ang) > 0)


@pytest.mark.slow
def test_campbell_data_shapes(turbo):
    data = campbell_data(turbo, [0.0, 10000.0, 30000.0], n_modes=4)
    assert data.frequency_hz.shape == (3, 4) and np.all(np.isfinite(data.frequency_hz))
    assert data.whirl[1] == [m.whirl for m in modal_analysis(turbo, 10000.0, 4)]
    with pytest.raises(ValueError, match="speeds"):
        campbell_data(turbo, [], 4)
    with pytest.raises(ValueError, match="speed must be a finite number"):
        modal_analysis(turbo, float("nan"))
