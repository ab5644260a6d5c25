"""FloatingRingBearing.fmu with a rotor FMU and masters that are not ours (issue 14).

The rotor is ``tests/independent_rotor/laval_disc_rotor.py``: a pythonfmu FMU of its own code
(RK4 at 1 us, the bearing forces held over the macro step), the disc of the Laval rotor of
[Schweizer] App. C.2.1 (examples/laval_rotor_c21.toml: disc 0.1 kg, unbalance 0.2 g mm, gravity,
run-up 0 -> 4000 Hz in 10 s). The rotor is cut at the disc: each bearing carries its journal
(0.799 g) and its half of the massless shaft (3e6 N/m between the disc and the two pinned
journals: 1.5e6 N/m per journal; exact for the symmetric motion of this symmetric system) with
``coupling_point = "shaft"``. The masters are a plain fmpy loop (``independent_rotor/
plain_master.py``: zero-order hold, Jacobi or Gauss-Seidel, no iteration) and libcosim.

Reference: ``frb-cosim run examples/laval_rotor_c21_frb.toml --reference`` (the monolithic
Radau model of the same physics with our rotor core), over a short window. Error: relative
orbit RMS of the disc (probe disk_centre) and of the left journal,
``sqrt(mean |r - r_ref|^2) / sqrt(mean |r_ref|^2)`` on the reference's output grid. Bounds
from the issue: 2 % at 20 and 50 us, 1 % at 10 us; measured (2026-12-17, 0.05 s of run-up):
0.001 to 0.005 % (docs/third_party_hosts.md has the whole table and the 0.5 s figures).
"""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import fmpy
import numpy as np
import pytest

from fmu_helpers import Inst, built_bearing_fmu
from orchestrator.cosim.results import load_results
from orchestrator.cosim.system_file import load_system_text
from orchestrator.reference.monolithic import run_reference

sys.path.insert(0, str(Path(__file__).parent / "independent_rotor"))
from plain_master import PlainMaster  # noqa: E402

pytestmark = pytest.mark.slow  # FMU builds, a reference run and co-simulations of 0.03-0.05 s

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "laval_rotor_c21_frb.toml"
ROTOR_SOURCE = Path(__file__).parent / "independent_rotor" / "laval_disc_rotor.py"
#: the example's bearings (examples/laval_rotor_c21_frb.toml), the journal and shaft half inside
BEARING = {"inner.D": 6.0e-3, "inner.B": 3.6e-3, "inner.C": 11.4e-6, "inner.eta": 0.010,
           "outer.D": 9.5e-3, "outer.B": 6.15e-3, "outer.C": 31.825e-6, "outer.eta": 0.015,
           "ring.m": 2.047e-3, "ring.J": 3.237e-8, "gravity": 9.81,
           "coupling_point": "shaft", "shaft.journal_m": 0.000799, "shaft.k": 1.5e6}
W_1500 = 2 * math.pi * 1500.0
T_RUNUP, T_1500 = 0.05, 0.05
#: master -> (algorithm, order, bearing parameters it needs)
MASTERS = {
    "jacobi": ("jacobi", ["rotor", "left", "right"], {}),
    "gs_rotor_first": ("gauss-seidel", ["rotor", "left", "right"], {"inputs_at": "step_end"}),
    "gs_bearing_first": ("gauss-seidel", ["left", "right", "rotor"], {"shaft.force_over": "this_step"}),
}


@pytest.fixture(scope="module")
def bearing_fmu(tmp_path_factory, fmu_cache_env):
    return built_bearing_fmu(tmp_path_factory)


@pytest.fixture(scope="module")
def rotor_fmu(tmp_path_factory):
    d = tmp_path_factory.mktemp("independent_rotor")
    proc = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(ROTOR_SOURCE), "-d", str(d)],
                          capture_output=True, text=True, cwd=d)
    assert proc.returncode == 0, proc.stderr
    return str(d / "LavalDiscRotor.fmu")


def _reference(tmp, text, rotor_text, stop):
    (tmp / "laval_rotor_c21.toml").write_text(rotor_text)
    d = load_system_text(text, base_dir=tmp)
    s = run_reference(d, tmp / "ref", stop_time=stop)
    assert s.status == "completed", s.message
    return load_results(tmp / "ref")


@pytest.fixture(scope="module")
def reference_runup(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ref_runup")
    return _reference(tmp, EXAMPLE.read_text(), (ROOT / "examples" / "laval_rotor_c21.toml").read_text(), T_RUNUP)


@pytest.fixture(scope="module")
def reference_1500(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ref_1500")
    rotor = (ROOT / "examples" / "laval_rotor_c21.toml").read_text()
    rotor = rotor.replace("start_speed = 0.0 ", f"start_speed = {W_1500!r} ")
    rotor = rotor.replace("end_speed = 25132.741228718345", f"end_speed = {W_1500!r}")
    assert rotor.count(repr(W_1500)) == 2
    return _reference(tmp, EXAMPLE.read_text(), rotor, T_1500)


def _plain_run(bearing_fmu, rotor_fmu, h, stop, master, rotor_params=None, bearing_extra=None):
    algorithm, order, extra = MASTERS[master]
    m = PlainMaster(h)
    m.add("rotor", rotor_fmu, rotor_params or {})
    for b in ("left", "right"):
        m.add(b, bearing_fmu, dict(BEARING, **extra, **(bearing_extra or {})))
        for q in ("x", "y", "vx", "vy"):
            m.connect("rotor", f"disc.{q}", b, f"shaft.{q}")
        m.connect("rotor", "omega", b, "journal.omega")
        m.connect(b, "shaft.Fx", "rotor", f"{b}.Fx")
        m.connect(b, "shaft.Fy", "rotor", f"{b}.Fy")
    rows, failure = m.run(stop, order, algorithm, every=1,
                          record={"rotor": ["disc.x", "disc.y"], "left": ["shaft.journal_x", "shaft.journal_y"]})
    messages = m.messages
    m.close()
    assert failure is None, (failure, [x for x in messages if x[1] >= 2][:3])
    return rows


def _errors(rows, ref):
    """Relative orbit RMS errors (disc, left journal) at the times both have (t > 0): the
    reference's grid is 5e-5 s, the rows' the macro step."""
    common, i_r, i_o = np.intersect1d(np.round(ref["time"], 9), np.round(rows[:, 0], 9), return_indices=True)
    keep = common > 0
    i_r, i_o = i_r[keep], i_o[keep]
    assert i_r.size >= 200, i_r.size
    out = []
    for cols, key in (((1, 2), "rotor.disk_centre"), ((3, 4), "rotor.left_bearing")):
        rx, ry = ref[key + ".x"][i_r], ref[key + ".y"][i_r]
        ex, ey = rows[i_o, cols[0]] - rx, rows[i_o, cols[1]] - ry
        out.append(math.sqrt(np.mean(ex**2 + ey**2) / np.mean(rx**2 + ry**2)))
    return out


@pytest.mark.parametrize("master,h", [("jacobi", 1e-5), ("jacobi", 2e-5), ("jacobi", 5e-5),
                                      ("gs_rotor_first", 2e-5), ("gs_rotor_first", 5e-5),
                                      ("gs_bearing_first", 5e-5)])
def test_plain_master_runup_matches_the_reference(bearing_fmu, rotor_fmu, reference_runup, master, h):
    rows = _plain_run(bearing_fmu, rotor_fmu, h, T_RUNUP, master)
    e_disc, e_journal = _errors(rows, reference_runup)
    bound = 0.01 if h <= 1e-5 else 0.02
    print(f"{master} H = {h * 1e6:g} us: disc {100 * e_disc:.4f} %, journal {100 * e_journal:.4f} %")
    assert e_disc < bound and e_journal < bound
    # and it is the dynamics, not a trivially small signal: the disc sags and swings by microns
    assert np.ptp(reference_runup["rotor.disk_centre.y"]) > 5e-6


def test_plain_jacobi_at_constant_1500_hz(bearing_fmu, rotor_fmu, reference_1500):
    """1500 Hz (a 1x orbit and the inner whirl near 730 Hz), H = 20 us: within 2 % with
    shaft.host_mass (the host's mass at P per bearing: half the disc), which removes the
    zero-order-hold bias of the host's position; without it the hold's own error shows."""
    rotor = {"omega0": W_1500, "alpha": 0.0}
    e = {}
    for m in (0.05, 0.0):
        rows = _plain_run(bearing_fmu, rotor_fmu, 2e-5, T_1500, "jacobi", rotor_params=rotor,
                          bearing_extra={"shaft.host_mass": m})
        e[m] = _errors(rows, reference_1500)
        print(f"1500 Hz, Jacobi, 20 us, shaft.host_mass = {m}: disc {100 * e[m][0]:.3f} %, "
              f"journal {100 * e[m][1]:.3f} %")
    assert max(e[0.05]) < 0.02
    assert e[0.0][0] > 1.5 * e[0.05][0] and max(e[0.0]) < 0.03  # measured 2.0 % and 0.9 %
    assert np.ptp(reference_1500["rotor.disk_centre.x"]) > 10e-6  # a 1x orbit of microns




@pytest.mark.parametrize("h", [2e-5, 5e-5])
def test_libcosim_runup_matches_the_reference(bearing_fmu, rotor_fmu, reference_runup, tmp_path, h):
    pytest.importorskip("libcosimpy")
    from libcosim_runner import run_libcosim
    n = int(round(T_RUNUP / h))
    connections = []
    for b in ("left", "right"):
        connections += [["rotor", f"disc.{q}", b, f"shaft.{q}"] for q in ("x", "y", "vx", "vy")]
        connections += [["rotor", "omega", b, "journal.omega"], [b, "shaft.Fx", "rotor", f"{b}.Fx"],
                        [b, "shaft.Fy", "rotor", f"{b}.Fy"]]
    spec = {"mode": "api", "n": n, "h_ns": int(round(h * 1e9)), "out": str(tmp_path / "lc.npz"),
            "fmus": {"rotor": rotor_fmu, "left": bearing_fmu, "right": bearing_fmu},
            "parameters": {"left": BEARING, "right": BEARING},  # libcosim is a Jacobi master
            "connections": connections,
            "signals": ["rotor.disc.x", "rotor.disc.y", "left.shaft.journal_x", "left.shaft.journal_y"]}
    lc = run_libcosim(tmp_path, spec)
    rows = np.column_stack([lc["time"], lc["rotor.disc.x"], lc["rotor.disc.y"], lc["left.shaft.journal_x"],
                            lc["left.shaft.journal_y"]])
    # libcosim's series: row k at t = k h (row 0 after initialization), as the plain master's
    e_disc, e_journal = _errors(rows, reference_runup)
    print(f"libcosim H = {h * 1e6:g} us: disc {100 * e_disc:.4f} %, journal {100 * e_journal:.4f} %")
    assert e_disc < 0.02 and e_journal < 0.02


def test_fmpy_validate_independent_rotor(rotor_fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(rotor_fmu) == []


# ------------------------------------------------------------------ errors of a diverging host

def test_journal_far_outside_the_clearance_is_an_error_at_once(bearing_fmu):
    """A journal input beyond input_eps_limit (1.5 by default) of the inner film is refused at
    the step that receives it, with a message naming journal.x / journal.y (PythonFMU 0.7.0:
    logged as an error, fmi2Discard from that fmi2DoStep)."""
    md = fmpy.read_model_description(bearing_fmu)
    unzipped = fmpy.extract(bearing_fmu)
    c = 8.0e-6  # the default inner clearance
    inst = Inst(md, unzipped, "div", reals={"journal.omega": 1000.0})
    try:
        assert inst.set(journal__x=0.5 * c) == 0 and inst.step() == 0 and not inst.errors()
        assert inst.set(journal__x=3.0 * c) == 0
        assert inst.step() == 2  # fmi2Discard at once
        err = " ".join(inst.errors())
        assert "journal.x, journal.y = (2.4e-05, 0) m" in err and "input_eps_limit = 1.5" in err, err
        eps = float(err.split("eccentricity ratio ")[1].split()[0])
        assert 2.9 < eps < 3.1, err
        assert inst.step() == 2  # and it stays refused
    finally:
        inst.close()


def test_shaft_point_driving_the_journal_out_is_an_error(bearing_fmu):
    md = fmpy.read_model_description(bearing_fmu)
    unzipped = fmpy.extract(bearing_fmu)
    inst = Inst(md, unzipped, "shaftdiv", strings={"coupling_point": "shaft"},
                reals={"journal.omega": 1000.0, "shaft.journal_m": 1e-3, "shaft.k": 1e6})
    try:
        assert inst.step() == 0
        assert inst.set(shaft__x=0.05) == 0  # 5 cm: a host that has diverged
        assert inst.step() == 2
        err = " ".join(inst.errors())
        assert "shaft.x, shaft.y" in err and "input_eps_limit" in err, err
        assert math.isfinite(inst.real("shaft.Fx"))
    finally:
        inst.close()
