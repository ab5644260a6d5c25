"""Bad-input campaign, files: what a new user and a hostile file give the command line.

Every case must end in one line on stderr that names the file, key or component, exit code 2,
no traceback, and no file written outside the target. Nothing here builds an FMU.
"""
from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from orchestrator.cli.main import main

REPO = Path(__file__).resolve().parents[1]
LAVAL_ROTOR = REPO / "examples" / "laval_rotor.toml"


def _one_line_error(capsys, *must_contain):
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "error" in ln]
    assert len(lines) == 1, err
    assert "Traceback" not in err, err
    for text in must_contain:
        assert str(text) in lines[0], (text, lines[0])
    return lines[0]


# ------------------------------------------------------------------------ non-UTF-8 text files

LATIN1 = "title = \"Rotor f\xfcr Pr\xfcfstand\"\n".encode("latin-1")


@pytest.mark.parametrize("command, what", [
    (["run", "{f}", "--out", "{d}/o", "--no-plots", "--no-progress"], "system file"),
    (["modal", "{f}", "--speeds", "0"], "rotor file"),
    (["study", "{f}", "--out", "{d}/s", "--no-progress"], "study file"),
])
def test_non_utf8_file_is_one_line_naming_the_file(tmp_path, capsys, command, what):
    f = tmp_path / "latin1.toml"
    f.write_bytes(LATIN1)
    args = [a.format(f=f, d=tmp_path) for a in command]
    assert main(args) == 2
    _one_line_error(capsys, what, f, "UTF-8", "0xfc")


# ------------------------------------------------------------------------ a huge rotor

def test_modal_of_a_huge_rotor_is_refused_before_numpy_allocates(tmp_path, capsys):
    text = LAVAL_ROTOR.read_text()
    nodes = ", ".join(repr(float(x)) for x in np.linspace(0.0, 0.08, 20000))
    text = text.replace("nodes = [0.0, 0.04, 0.08]", f"nodes = [{nodes}]")
    text = text.replace("rho = 0.0 ", "rho = 7800.0 ")
    f = tmp_path / "huge.toml"
    f.write_text(text)
    assert main(["modal", str(f), "--speeds", "0", "--format", "json"]) == 2
    line = _one_line_error(capsys, f, "20000 nodes", "GiB")
    assert "1525.9 GiB" in line  # the dense eigenproblem it would have asked for


def test_modal_degenerate_pairs_come_out_in_rising_frequency():
    """The round-off order of a degenerate pair (seen on some CPUs: 2351.2601144403716 then
    2351.26011443737 Hz) is replaced by the frequency order."""
    from fmu_rotor.modal import degenerate_pairs_by_frequency

    w1, w2 = 2 * np.pi * 2351.2601144403716, 2 * np.pi * 2351.26011443737
    lam = np.array([-1.0 + 1j * 100.0, -0.5 + 1j * w1, -0.5000001 + 1j * w2, -2.0 + 1j * 20000.0])
    order = degenerate_pairs_by_frequency(lam)
    assert list(order) == [0, 2, 1, 3]
    assert list(np.diff(lam[order].imag) > 0) == [True, True, True]


# ------------------------------------------------------------------------ crafted FMU archives

SYSTEM = """
[simulation]
stop_time = 0.001
macro_step = 1e-5
[components.thing]
fmu = "{fmu}"
"""


def _zip(path: Path, members: dict) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)
    return path


@pytest.mark.parametrize("kind, expect", [
    ("not_zip", "not a zip archive"),
    ("absolute_member", "'/tmp/frb_campaign_evil.txt' has an absolute name"),
    ("dotdot_member", "'../../frb_campaign_evil.txt' has an absolute name or leaves the archive"),
    ("no_model_description", "no modelDescription.xml"),
    ("broken_xml", "modelDescription.xml cannot be read"),
])
def test_crafted_fmu_archive_is_one_line_naming_component_and_file(tmp_path, capsys, kind, expect):
    fmu = tmp_path / f"{kind}.fmu"
    if kind == "not_zip":
        fmu.write_bytes(b"this is not a zip file")
    elif kind == "absolute_member":
        _zip(fmu, {"modelDescription.xml": "<x/>", "/tmp/frb_campaign_evil.txt": "x"})
    elif kind == "dotdot_member":
        _zip(fmu, {"modelDescription.xml": "<x/>", "../../frb_campaign_evil.txt": "x"})
    elif kind == "no_model_description":
        _zip(fmu, {"binaries/linux64/x.so": "x"})
    else:
        _zip(fmu, {"modelDescription.xml": "<fmiModelDescription"})
    sysf = tmp_path / "system.toml"
    sysf.write_text(SYSTEM.format(fmu=fmu.name))
    assert main(["run", str(sysf), "--out", str(tmp_path / "out"), "--no-plots", "--no-progress"]) == 2
    _one_line_error(capsys, "component 'thing'", fmu, expect)
    assert not Path("/tmp/frb_campaign_evil.txt").exists()
    assert not (tmp_path.parent / "frb_campaign_evil.txt").exists()
    assert not (tmp_path / "out" / "results.h5").exists()


# ------------------------------------------------------------------------ ssp-import

_MD = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{{g{i}}}" generationTool="t">
  <CoSimulation modelIdentifier="M"/>
  <ModelVariables>
    <ScalarVariable name="p" valueReference="0" causality="parameter" variability="fixed"><Real start="1.0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>"""


def _fmu_bytes(i: int) -> bytes:
    b = io.BytesIO()
    with zipfile.ZipFile(b, "w") as z:
        z.writestr("modelDescription.xml", _MD.format(i=i))
    return b.getvalue()


def _ssp(path: Path, second_name: str) -> Path:
    comps = "".join(f'<ssd:Component name="{n}" type="application/x-fmu-sharedlibrary" source="{src}"/>'
                    for n, src in (("a", "resources/x/M.fmu"), (second_name, "resources/y/M.fmu")))
    ssd = ('<?xml version="1.0" encoding="UTF-8"?>'
           '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
           'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="s">'
           f'<ssd:System name="sys"><ssd:Elements>{comps}</ssd:Elements></ssd:System>'
           '</ssd:SystemStructureDescription>')
    # two different FMUs with the same file name: the second one gets the component's name
    return _zip(path, {"SystemStructure.ssd": ssd, "resources/x/M.fmu": _fmu_bytes(1),
                       "resources/y/M.fmu": _fmu_bytes(2)})


@pytest.mark.parametrize("second", ["../../frb_escape", "/tmp/frb_campaign_abs", "..", "a/../../b", "\\..\\c"])
def test_ssp_import_writes_only_inside_the_target(tmp_path, capsys, second):
    ssp = _ssp(tmp_path / "crafted.ssp", second)
    out = tmp_path / "deep" / "er" / "system.toml"
    before = {p for p in tmp_path.rglob("*")}
    assert main(["ssp-import", str(ssp), "--out", str(out)]) == 0, capsys.readouterr().err
    target = (out.parent / "system_fmus").resolve()
    new = {p for p in tmp_path.rglob("*")} - before
    for p in new:
        assert p.resolve() == out.resolve() or target in p.resolve().parents or p.resolve() == target \
            or p.resolve() in target.parents, p
    fmus = sorted(target.iterdir())
    assert len(fmus) == 2 and all(f.suffix == ".fmu" for f in fmus)
    assert not list(Path("/tmp").glob("frb_campaign_abs*"))
    # the system file refers to both, and they differ
    text = out.read_text()
    assert text.count("system_fmus/") == 2
    assert fmus[0].read_bytes() != fmus[1].read_bytes()


# ------------------------------------------------------------------------ bad parameters

def test_negative_fixed_ring_mass_is_refused_naming_the_parameter():
    from fmu_bearing.bearing_params import validate_parameters

    with pytest.raises(ValueError, match="ring.m must be >= 0"):
        validate_parameters({"ring.fixed": True, "ring.m": -1.0})
    with pytest.raises(ValueError, match="ring.J must be >= 0"):
        validate_parameters({"ring.fixed": True, "ring.J": -1e-9})
    p = validate_parameters({"ring.fixed": True, "ring.m": 0.0})  # a massless fixed ring is fine
    assert p["ring.m"] == 0.0


# ------------------------------------------------------------------------ crafted state blobs

def _support():
    from orchestrator.fmi import slave_support

    return slave_support


class _Evil:
    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        import os

        return (os.system, (f"touch {self.path}",))


def test_crafted_pickle_state_runs_no_code(tmp_path):
    import pickle

    s = _support()
    marker = tmp_path / "pwned"
    blob = pickle.dumps({"values": [_Evil(marker)], "hidden": None})
    state = s.FmuSlaveBase._fmu_state_from_bytes(blob)
    assert not marker.exists()
    assert state["invalid"] and "bad magic number" in state["reason"]


def test_state_codec_round_trip_is_exact():
    s = _support()
    state = {"values": [1.0, -0.0, float("nan"), float("inf"), 3, True, "step_start"],
             "error": None, "initialized": True, "start_time": 0.0,
             "hidden": {"key": (1e-5, "finite", (True, 2)), "core": {
                 "q": np.random.default_rng(1).normal(size=(7, 3)), "n": np.int64(42),
                 "flags": np.array([True, False]), "c": np.array([1 + 2j]), "big_endian": np.arange(4, dtype=">f8"),
                 "empty": np.zeros((0, 5)), "raw": b"\x00\x01"}, "h_prev": None}}
    back = s.decode_state(s.encode_state(state))
    assert back["values"][:2] == [1.0, -0.0] and str(back["values"][1]) == "-0.0"
    assert np.isnan(back["values"][2]) and back["values"][3:] == [float("inf"), 3, True, "step_start"]
    core, core0 = back["hidden"]["core"], state["hidden"]["core"]
    assert back["hidden"]["key"] == (1e-5, "finite", (True, 2))
    for k in ("q", "flags", "c", "empty"):
        assert core[k].dtype == core0[k].dtype and core[k].shape == core0[k].shape
        assert core[k].tobytes() == core0[k].tobytes()
        assert core[k].flags.writeable
    assert np.array_equal(core["big_endian"], np.arange(4.0))
    assert core["n"] == 42 and isinstance(core["n"], np.integer)
    assert core["raw"] == b"\x00\x01"


def test_malformed_state_blobs_are_rejected_with_a_reason():
    s = _support()
    good = s.encode_state({"values": [1.0], "hidden": {"a": np.arange(10.0)}})
    header_len = int.from_bytes(good[12:20], "little")
    header = json.loads(good[28:28 + header_len])
    cases = {
        "empty": b"",
        "truncated": good[:-3],
        "extended": good + b"\x00",
        "version": good[:8] + (99).to_bytes(4, "little") + good[12:],
        "object dtype": None, "array overruns": None, "shape lies": None, "deep": None,
    }

    def with_header(h):
        raw = json.dumps(h).encode()
        data = good[28 + header_len:]
        return good[:12] + len(raw).to_bytes(8, "little") + len(data).to_bytes(8, "little") + raw + data

    arr = header["v"][1]["v"][0]
    cases["object dtype"] = with_header(_replace(header, arr, dict(arr, dtype="|O")))
    cases["array overruns"] = with_header(_replace(header, arr, dict(arr, off=10 ** 12)))
    cases["shape lies"] = with_header(_replace(header, arr, dict(arr, shape=[10 ** 9])))
    deep = {"t": "n"}
    for _ in range(200):
        deep = {"t": "l", "v": [deep]}
    cases["deep"] = with_header(deep)
    for name, blob in cases.items():
        with pytest.raises(s.StateFormatError):
            s.decode_state(blob)
        state = s.FmuSlaveBase._fmu_state_from_bytes(blob)
        assert state["invalid"] and state["reason"].startswith("fmi2DeSerializeFMUstate: "), name
    rng = np.random.default_rng(0)  # random damage: never an exception other than the format's
    for _ in range(300):
        b = bytearray(good)
        for i in rng.integers(0, len(b), size=3):
            b[i] = rng.integers(0, 256)
        try:
            s.decode_state(bytes(b))
        except s.StateFormatError:
            pass


def _replace(tree, old, new):
    if tree is old:
        return new
    if isinstance(tree, dict):
        return {k: _replace(v, old, new) for k, v in tree.items()}
    if isinstance(tree, list):
        return [_replace(v, old, new) for v in tree]
    return tree


def test_slave_support_imports_no_pickle_for_bytes():
    """The byte (de)serializers of the FMU state never reach pickle (a source-level guard: the
    vendored support module goes into every FMU)."""
    import inspect

    s = _support()
    for fn in (s.FmuSlaveBase._fmu_state_from_bytes, s.FmuSlaveBase._fmu_state_to_bytes, s.decode_state,
               s.encode_state):
        assert "pickle" not in inspect.getsource(fn).replace("unpickles", "")
