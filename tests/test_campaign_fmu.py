"""Fault campaign inside the bearing FMU: crafted state blobs through
fmi2DeSerializeFMUstate, unknown value references, bad parameters, damaged blobs.

Every case: no exception out of the slave, no host crash, an error logged that names what is wrong,
and the instance still answers (the next fmi2DoStep is refused with fmi2Discard).
"""
from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")

from fmu_helpers import Inst  # noqa: E402

from orchestrator.fmi import build_registered  # noqa: E402

H = 1e-5
FMI2_DISCARD = 2
INPUTS = ("journal.x", "journal.y", "journal.vx", "journal.vy", "journal.omega")


@pytest.fixture(scope="module")
def bearing(tmp_path_factory, fmu_cache_env):
    out = tmp_path_factory.getbasetemp() / "bearing_fmu"  # shared with the other bearing FMU tests
    path = out / "FloatingRingBearing.fmu"
    if not path.is_file():
        assert build_registered("bearing", out) == path
    md = fmpy.read_model_description(str(path))
    return md, fmpy.extract(str(path))


def _steps(inst, n):
    for _ in range(n):
        inst.set_many(dict(zip(INPUTS, [2e-6, 1e-6, 0.0, 0.0, 16000.0])))
        assert inst.step() == 0, inst.msgs


class _Evil:
    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        import os

        return (os.system, (f"touch {self.path}",))


@pytest.mark.slow
def test_crafted_pickle_through_deserialize_runs_no_code(bearing, tmp_path):
    md, unzipped = bearing
    marker = tmp_path / "created_by_the_state"
    a = Inst(md, unzipped, "crafted_state")
    try:
        _steps(a, 3)
        # a state as the old pickle format would have read it, carrying code
        blob = pickle.dumps({"values": [_Evil(marker)] * 3, "error": None, "initialized": True,
                             "start_time": 0.0, "hidden": _Evil(marker)}, protocol=2)
        st = a.s.deSerializeFMUstate(blob)
        assert not marker.exists()
        a._call(a.s.setFMUstate, st)
        assert not marker.exists()
        errs = a.errors()
        assert any("setFMUstate" in e and "invalid" in e and "bad magic number" in e for e in errs), errs
        assert a.step() == FMI2_DISCARD  # latched: the host sees it at the next step
        a.s.freeFMUstate(st)
    finally:
        a.close()
    assert not marker.exists()


def test_damaged_and_foreign_state_blobs_give_an_error_never_a_crash(bearing):
    md, unzipped = bearing
    a = Inst(md, unzipped, "damaged_state")
    try:
        _steps(a, 3)
        state = a.s.getFMUstate()
        good = bytes(a.s.serializeFMUstate(state))
        a.s.freeFMUstate(state)
        assert good.startswith(b"FRBSTAT\0")
        rng = np.random.default_rng(3)
        blobs = [b"", b"\x00" * 7, good[:40], good[:-1], good + b"!", b"FRBSTAT\0" + b"\xff" * 40]
        for _ in range(20):
            b = bytearray(good)
            for i in rng.integers(0, len(b), size=2):
                b[i] = rng.integers(0, 256)
            blobs.append(bytes(b))
        for blob in blobs:
            b = Inst(md, unzipped, "victim")
            try:
                st = b.s.deSerializeFMUstate(blob)
                b._call(b.s.setFMUstate, st)
                b.s.freeFMUstate(st)
                if b.errors():  # rejected: named, latched
                    assert all("setFMUstate" in e or "do_step" in e for e in b.errors()), b.errors()
                    assert b.step() == FMI2_DISCARD
                else:  # a flip inside an array's numbers is a valid (other) state: it must step
                    status = b.step()
                    assert status in (0, FMI2_DISCARD)
                    assert np.all(np.isfinite(b.out())) or status == FMI2_DISCARD
            finally:
                b.close()
        # the good blob still restores
        c = Inst(md, unzipped, "restored")
        try:
            st = c.s.deSerializeFMUstate(good)
            c.s.setFMUstate(st)
            c.s.freeFMUstate(st)
            assert c.errors() == []
        finally:
            c.close()
    finally:
        a.close()


def test_unknown_value_references_are_errors_naming_the_reference(bearing):
    md, unzipped = bearing
    a = Inst(md, unzipped, "unknown_vr")
    try:
        real_vr = a.vr["journal.Fx"]
        bool_vr = a.vr["ring.fixed"]
        values = a.s.getReal([real_vr, 987654])
        assert values[1] == 0.0
        errs = a.errors()
        assert any("getReal" in e and "987654" in e and "no such variable" in e for e in errs), errs
        a.s.getReal([bool_vr])
        assert any("getReal" in e and f"{bool_vr} (ring.fixed is Boolean)" in e for e in a.errors()), a.errors()
        a.s.getBoolean([real_vr])
        assert any("getBoolean" in e and "journal.Fx is Real" in e for e in a.errors()), a.errors()
        a._call(a.s.setReal, [424242], [1.0])
        assert any("setReal" in e and "424242" in e for e in a.errors()), a.errors()
        assert a.step() == FMI2_DISCARD  # the error is latched
    finally:
        a.close()


@pytest.mark.parametrize("reals, name", [({"ring.m": -1.0}, "ring.m"), ({"ring.J": -1e-9}, "ring.J")])
def test_negative_ring_mass_with_a_fixed_ring_fails_initialization(bearing, reals, name):
    md, unzipped = bearing
    a = Inst(md, unzipped, "fixed_ring", booleans={"ring.fixed": True}, reals=reals)
    try:
        assert any(f"{name} must be >= 0" in e for e in a.errors()), a.msgs
        assert a.step() == FMI2_DISCARD
        assert all(math.isfinite(x) for x in a.out())
    finally:
        a.close()
