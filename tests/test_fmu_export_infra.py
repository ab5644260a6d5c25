"""orchestrator.fmi: declarations, build_fmu, vendoring, stable numba cache, safe slave.

Uses a toy FMU (a numba kernel in a throw-away core package) so that the infrastructure is
tested independently of the physics: unit post-processing and fmpy validate, import from the
stable cache and numba cache hits across processes, fallback when the cache is not writable,
two builds with the same model identifier and package name in one process, errors in hooks
and a damaged FMU giving error statuses (never a crash), state of discrete outputs, the CLI,
the mended PythonFMU binary and clean process exits.
"""
from __future__ import annotations

import importlib.util
import json
import os
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy import calloc, free  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import (  # noqa: E402
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.validation import validate_fmu  # noqa: E402

from orchestrator.fmi import BuildError, Variable, build_fmu, postprocess_model_description  # noqa: E402
from orchestrator.fmi.slave_support import UNITS, check_declaration  # noqa: E402

from fmu_helpers import CLEAN_PRELUDE, run_clean  # noqa: E402

REPO = Path(__file__).resolve().parents[1]

# ---------------------------------------------------------------------------------- the toy FMU

TOY_KERNEL = '''
from numba import njit

GAIN = {gain}


@njit(cache=True)
def scale(x):
    return GAIN * x
'''

TOY_INTERFACE = '''
def _v(name, causality, variability, type_, unit, start, description):
    return {"name": name, "causality": causality, "variability": variability, "type": type_,
            "unit": unit, "start": start, "description": description}


def variables():
    return [
        _v("gain", "parameter", "fixed", "Real", "1", 1.0, "extra factor"),
        _v("u", "input", "continuous", "Real", "N", 0.0, "input force"),
        _v("y", "output", "continuous", "Real", "N.s", 0.0, "integral of GAIN*gain*u"),
        _v("count", "output", "discrete", "Integer", None, 0, "steps done"),
        _v("where", "output", "discrete", "String", None, "", "where the core was imported from"),
        _v("cache_hits", "output", "discrete", "Integer", None, 0, "numba cache hits of the kernel"),
        _v("even", "output", "discrete", "Boolean", None, True, "count is even"),
    ]
'''

TOY_SLAVE = '''
"""The toy FMU's adapter: a real module of the toy core package (relative imports only)."""
from . import fmu_interface, kernel


class ToyAdapter:
    def fmu_declare(self):
        return fmu_interface.variables()

    def fmu_initialize(self):
        if self.value("gain") == 13.0:
            raise ValueError("gain = 13 is refused by the toy core")
        self.acc = 0.0
        self.n = 0
        self.set_value("where", self.build_info["imported_from"])

    def fmu_step(self, t, h):
        self.acc += kernel.scale(self.value("u")) * self.value("gain") * h
        self.n += 1
        self.set_value("y", self.acc)
        self.set_value("count", self.n)
        self.set_value("even", self.n % 2 == 0)
        self.set_value("cache_hits", int(sum(kernel.scale.stats.cache_hits.values())))

    def fmu_get_hidden_state(self):
        return {"acc": self.acc, "n": self.n}

    def fmu_set_hidden_state(self, s):
        self.acc, self.n = s["acc"], s["n"]
'''
TOY_ADAPTER = "slave:ToyAdapter"


def _toy_sources(root: Path, gain: float) -> tuple[Path, Path]:
    pkg = root / "toycore"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text('"""toy core"""\n')
    (pkg / "kernel.py").write_text(TOY_KERNEL.format(gain=gain))
    (pkg / "fmu_interface.py").write_text(TOY_INTERFACE)
    (pkg / "slave.py").write_text(TOY_SLAVE)
    return pkg, TOY_ADAPTER


def _toy_variables(pkg: Path):
    """The toy's declaration (plain data), imported as the build host does."""
    alias = f"toycore_for_tests_{abs(hash(str(pkg)))}"
    spec = importlib.util.spec_from_file_location(alias, pkg / "__init__.py", submodule_search_locations=[str(pkg)])
    mod = importlib.util.module_from_spec(spec)
    sys.modules[alias] = mod
    spec.loader.exec_module(mod)
    return importlib.import_module(alias + ".fmu_interface").variables()


def build_toy(root: Path, gain: float, **kw) -> Path:
    pkg, slave = _toy_sources(root / "src", gain)
    return build_fmu("ToySlave", slave, [pkg], root / "out", variables=_toy_variables(pkg),
                     model_description_html="<p>toy</p>", description="toy FMU", **kw)


@pytest.fixture(scope="module", autouse=True)
def fmu_cache_env(tmp_path_factory):
    """In-process instances copy their core to a temp cache, not to the user's ~/.cache."""
    old = os.environ.get("FRB_COSIM_FMU_CACHE")
    os.environ["FRB_COSIM_FMU_CACHE"] = str(tmp_path_factory.mktemp("toy_cache"))
    yield
    if old is None:
        os.environ.pop("FRB_COSIM_FMU_CACHE", None)
    else:
        os.environ["FRB_COSIM_FMU_CACHE"] = old


@pytest.fixture(scope="session")
def toy_fmus(tmp_path_factory):
    base = tmp_path_factory.getbasetemp() / "toy_fmus"
    if not (base / "g2" / "out" / "ToySlave.fmu").is_file():
        build_toy(base / "g2", 2.0)
        build_toy(base / "g5", 5.0)
    return {2.0: str(base / "g2" / "out" / "ToySlave.fmu"), 5.0: str(base / "g5" / "out" / "ToySlave.fmu")}


class Inst:
    def __init__(self, fmu_path, name, reals=None, init=True):
        self.msgs = []

        def log(env, inst, status, category, message):
            self.msgs.append((int(status), message.decode("utf-8", "replace")))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._cb = cb
        md = fmpy.read_model_description(fmu_path)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.s = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(fmu_path),
                           modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.s.instantiate(callbacks=cb, loggingOn=True)
        for k, v in (reals or {}).items():
            self.s.setReal([self.vr[k]], [v])
        self.t = 0.0
        if init:
            self.s.setupExperiment(startTime=0.0)
            self.s.enterInitializationMode()
            self.s.exitInitializationMode()

    def step(self, h=0.5):
        try:
            self.s.doStep(self.t, h)
        except FMICallException as exc:
            return exc.status
        self.t += h
        return 0

    def real(self, name):
        return self.s.getReal([self.vr[name]])[0]

    def errors(self):
        return [m for st, m in self.msgs if st >= 3]

    def close(self):
        self.s.terminate()
        self.s.freeInstance()


# ---------------------------------------------------------------------------------- declarations

@pytest.mark.parametrize("kwargs,needle", [
    (dict(type="Integer", unit=None, start=0, variability="continuous"), "continuous"),
    (dict(unit=None), "unit"),
    (dict(unit="furlong"), "unit"),
    (dict(unit="m", display_unit="rpm"), "display unit"),
    (dict(causality="parameter", variability="continuous"), "parameter"),
    (dict(description=""), "description"),
    (dict(start=float("nan")), "finite"),
    (dict(type="String", unit=None, start=1.0, variability="discrete"), "start"),
    (dict(type="Boolean", unit="m", start=True, variability="discrete"), "units on Real"),
    (dict(causality="sideways"), "causality"),
])
def test_variable_declaration_rejects(kwargs, needle):
    base = dict(name="a.b", causality="output", variability="continuous", type="Real", unit="m",
                start=0.0, description="something")
    base.update(kwargs)
    with pytest.raises(ValueError, match=needle):
        Variable(**base)


def test_outputs_default_to_initial_exact_and_names_unique():
    v = Variable("y", "output", "continuous", "Real", "N", 1, "force")
    assert v.initial == "exact" and v.start == 1.0 and isinstance(v.start, float)
    assert Variable("p", "parameter", "fixed", "Real", "m", 0.0, "length").initial is None
    with pytest.raises(ValueError, match="declared twice"):
        check_declaration([v, v])
    assert UNITS["rad/s"].display_units[0][0] == "rpm"
    assert UNITS["K"].display_units[0] == ("degC", 1.0, -273.15)


def test_postprocess_rejects_a_model_description_that_differs_from_the_declaration():
    decl = [Variable("u", "input", "continuous", "Real", "N", 0.0, "force"),
            Variable("y", "output", "continuous", "Real", "m", 0.0, "position")]
    xml = b"""<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0" modelName="X" guid="g">
    <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" initial="exact"><Real start="0"/></ScalarVariable>
    </ModelVariables><ModelStructure/></fmiModelDescription>"""
    out = postprocess_model_description(xml, decl).decode()
    assert '<Real start="0.0" unit="N"/>' in out and 'unit="m"' in out
    assert out.index("<UnitDefinitions>") < out.index("<ModelVariables>")
    with pytest.raises(BuildError, match="missing"):
        postprocess_model_description(xml, decl + [Variable("z", "output", "continuous", "Real", "m", 0.0, "z")])
    bad = [decl[0], Variable("y", "output", "discrete", "Real", "m", 0.0, "position")]
    with pytest.raises(BuildError, match="variability"):
        postprocess_model_description(xml, bad)


# ---------------------------------------------------------------------------------- toy FMU built

def test_toy_fmu_is_valid_with_units_and_docs(toy_fmus):
    path = toy_fmus[2.0]
    assert validate_fmu(path) == []
    md = fmpy.read_model_description(path)
    assert sorted(u.name for u in md.unitDefinitions) == ["1", "N", "N.s"]
    by = {v.name: v for v in md.modelVariables}
    assert by["u"].unit == "N" and by["y"].unit == "N.s" and by["gain"].unit == "1"
    assert by["count"].variability == "discrete" and by["count"].initial == "exact"
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    with zipfile.ZipFile(path) as z:
        doc = z.read("documentation/index.html").decode()
        info = json.loads(z.read("resources/frb_build_info.json"))
    assert "<code>cache_hits</code>" in doc and "numba cache hits of the kernel" in doc
    assert info["primary_package"].startswith("frb_toycore_0_1_0_")
    with zipfile.ZipFile(toy_fmus[5.0]) as z:
        info5 = json.loads(z.read("resources/frb_build_info.json"))
    assert info5["primary_package"] != info["primary_package"]  # content hash differs
    assert info5["slave_module"] != info["slave_module"]


def test_state_of_discrete_outputs_and_hidden_state(toy_fmus):
    a = Inst(toy_fmus[2.0], "st")
    try:
        a.s.setReal([a.vr["u"]], [1.5])
        for _ in range(3):
            assert a.step() == 0
        st = a.s.getFMUstate()
        t = a.t
        for _ in range(4):
            a.step()
        y7, n7 = a.real("y"), a.s.getInteger([a.vr["count"]])[0]
        a.s.setFMUstate(st)
        a.t = t
        assert a.s.getInteger([a.vr["count"]])[0] == 3 and not a.s.getBoolean([a.vr["even"]])[0]
        for _ in range(4):
            a.step()
        assert a.real("y") == y7 and a.s.getInteger([a.vr["count"]])[0] == n7 == 7
        assert y7 == pytest.approx(2.0 * 1.5 * 0.5 * 7, rel=1e-15)
        a.s.freeFMUstate(st)
    finally:
        a.close()


def test_two_builds_with_the_same_names_are_independent_in_one_process(toy_fmus):
    a = Inst(toy_fmus[2.0], "g2")
    b = Inst(toy_fmus[5.0], "g5")
    c = Inst(toy_fmus[2.0], "g2bis", reals={"gain": 3.0})
    try:
        for inst in (a, b, c):
            inst.s.setReal([inst.vr["u"]], [1.0])
        for _ in range(4):
            for inst in (b, a, c):
                assert inst.step() == 0
        assert a.real("y") == pytest.approx(2.0 * 2.0)
        assert b.real("y") == pytest.approx(5.0 * 2.0)
        assert c.real("y") == pytest.approx(2.0 * 3.0 * 2.0)
    finally:
        for inst in (a, b, c):
            inst.close()


def test_exception_in_a_hook_gives_error_status_not_a_crash(toy_fmus):
    a = Inst(toy_fmus[2.0], "unlucky", reals={"gain": 13.0})
    try:
        assert any("gain = 13 is refused" in m for m in a.errors()), a.msgs
        assert a.step() != 0
        assert a.step() != 0
        assert a.real("y") == 0.0
        a.s.setReal([a.vr["u"]], [float("inf")])
        assert any("u = inf rejected" in m for m in a.errors())
    finally:
        a.close()


_RUN = CLEAN_PRELUDE + textwrap.dedent(r"""
    import json
    import fmpy
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi1 import FMICallException
    path = sys.argv[1]
    md = fmpy.read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(path), modelIdentifier="ToySlave", instanceName="x")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    try:
        s.setReal([vr["u"]], [1.0]) if "u" in vr else None
        s.doStep(0.0, 1.0)
        status = 0
    except FMICallException as exc:
        status = exc.status
    res = {"status": status}
    if status == 0:
        res.update(where=s.getString([vr["where"]])[0].decode(), hits=s.getInteger([vr["cache_hits"]])[0],
                   y=s.getReal([vr["y"]])[0])
    s.terminate()
    s.freeInstance()
    print(json.dumps(res))
""")


def _run_clean(tmp_path, fmu, cache):
    proc = run_clean(_RUN, [fmu], tmp_path, cache)
    assert proc.returncode == 0, f"rc={proc.returncode}\n{proc.stdout}\n{proc.stderr[-3000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_stable_cache_makes_numba_cache_hit_in_the_next_process(toy_fmus, tmp_path):
    cache = tmp_path / "cache"
    first = _run_clean(tmp_path, toy_fmus[5.0], cache)
    second = _run_clean(tmp_path, toy_fmus[5.0], cache)
    assert first["status"] == 0 and first["where"] == "cache" and first["y"] == 5.0
    assert first["hits"] == 0  # compiled in the first process ...
    assert second["where"] == "cache" and second["hits"] >= 1  # ... loaded from its cache in the next
    (pkg,) = cache.iterdir()
    assert (pkg / ".frb_vendored_complete").read_text() in pkg.name
    assert list(pkg.rglob("*.nbi"))


def test_built_fmus_carry_the_mended_pythonfmu_binary(toy_fmus):
    """build_fmu mends the use-after-free in PythonFMU's exit finalizer (pythonfmu_exit_fix);
    the binary differs from PythonFMU's only in the 5 bytes of that tail jump."""
    import pythonfmu

    from orchestrator.fmi.pythonfmu_exit_fix import patch_exit_finalizer

    shipped = (Path(pythonfmu.__file__).parent / "resources/binaries/linux64/libpythonfmu-export.so").read_bytes()
    with zipfile.ZipFile(toy_fmus[5.0]) as z:
        built = z.read("binaries/linux64/ToySlave.so")
    assert patch_exit_finalizer(built).status == "already patched"
    assert len(built) == len(shipped) and 1 <= sum(a != b for a, b in zip(built, shipped)) <= 5
    assert built == patch_exit_finalizer(shipped).data


@pytest.mark.slow
def test_processes_loading_cached_kernels_exit_cleanly(toy_fmus, tmp_path):
    """Regression: with PythonFMU's own binary, 9 of 20 processes that loaded the toy FMU's
    cached kernel aborted at exit with "corrupted double-linked list" (the use-after-free that
    pythonfmu_exit_fix mends; PythonFMU 0.7.0, numba 0.68); with the mended binary 0 of 70."""
    cache = tmp_path / "cache"
    _run_clean(tmp_path, toy_fmus[5.0], cache)  # compile and save
    for _ in range(6):
        res = _run_clean(tmp_path, toy_fmus[5.0], cache)  # asserts return code 0
        assert res["hits"] >= 1


def test_unwritable_cache_falls_back_to_resources(toy_fmus, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    res = _run_clean(tmp_path, toy_fmus[2.0], blocker / "cache")
    assert res["status"] == 0 and res["where"] == "resources" and res["y"] == 2.0


def test_damaged_fmu_reports_an_error_instead_of_crashing(toy_fmus, tmp_path):
    src = Path(toy_fmus[2.0])
    damaged = tmp_path / "ToySlave.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(damaged, "w") as zout:
        for item in zin.infolist():
            if item.filename.endswith("/kernel.py"):
                zout.writestr(item, "raise RuntimeError('damaged kernel')\n")
            elif item.filename.endswith("frb_build_info.json"):
                info = json.loads(zin.read(item))
                info["content_hash"] = "damaged"  # a fresh cache entry: do not reuse a good copy
                zout.writestr(item, json.dumps(info))
            else:
                zout.writestr(item, zin.read(item))
    res = _run_clean(tmp_path, damaged, tmp_path / "cache")
    assert res["status"] != 0
    # and with the support module gone entirely: the stand-in slave reports it
    broken = tmp_path / "broken" / "ToySlave.fmu"
    broken.parent.mkdir()
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(broken, "w") as zout:
        for item in zin.infolist():
            if not item.filename.endswith("_fmu_support.py"):
                zout.writestr(item, zin.read(item))
    res = _run_clean(tmp_path, broken, tmp_path / "cache2")
    assert res["status"] != 0


def test_build_errors_are_reported(tmp_path):
    pkg, slave = _toy_sources(tmp_path / "src", 1.0)
    decl = _toy_variables(pkg)
    with pytest.raises(BuildError, match="has no class Other"):
        build_fmu("ToySlave", "slave:Other", [pkg], tmp_path / "out", variables=decl)
    with pytest.raises(BuildError, match="not of the form"):
        build_fmu("ToySlave", "slave.ToyAdapter", [pkg], tmp_path / "out", variables=decl)
    with pytest.raises(BuildError, match="not found"):
        build_fmu("ToySlave", "missing:ToyAdapter", [pkg], tmp_path / "out", variables=decl)
    extra = decl + [Variable("z", "output", "continuous", "Real", "m", 0.0, "not registered by the slave")]
    with pytest.raises(BuildError, match="missing \\['z'\\]"):
        build_fmu("ToySlave", slave, [pkg], tmp_path / "out", variables=extra)
    (pkg / "fmu_interface.py").write_text(TOY_INTERFACE.replace('"gain", "parameter",', '"gain", "parameterx",'))
    with pytest.raises(BuildError, match="fails to instantiate"):
        build_fmu("ToySlave", slave, [pkg], tmp_path / "out", variables=decl)
    # a vendored module that imports the project instead of using relative imports
    (pkg / "fmu_interface.py").write_text("from orchestrator.fmi.slave_support import Variable\n"
                                          + TOY_INTERFACE)
    with pytest.raises(BuildError, match="does not ship"):
        build_fmu("ToySlave", slave, [pkg], tmp_path / "out", variables=decl)


# ---------------------------------------------------------------------------------- CLI

@pytest.mark.slow
def test_build_cli(tmp_path, capsys):
    from orchestrator.cli.main import main

    out = tmp_path / "dist"
    assert main(["build", "--out", str(out)]) == 0
    assert (out / "FlexibleRotor.fmu").is_file()
    assert validate_fmu(str(out / "FlexibleRotor.fmu")) == []
    bearing_ready = importlib.util.find_spec("fmu_bearing.fmu_interface") is not None
    assert (out / "FloatingRingBearing.fmu").is_file() == bearing_ready
    if not bearing_ready:
        assert main(["build", "--only", "bearing", "--out", str(out)]) == 2
        assert "fmu_bearing.fmu_interface" in capsys.readouterr().err
    assert main(["build", "--only", "rotor", "--rotor", str(tmp_path / "missing.toml"), "--out", str(out)]) == 2
    assert "rotor file not found" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[shaft]\nnodez = [0.0, 0.1]\n")
    assert main(["build", "--only", "rotor", "--rotor", str(bad), "--out", str(out)]) == 2
    assert main(["build", "--only", "bearing", "--rotor", str(bad), "--out", str(out)]) == 2


def test_value_access_fast_paths_keep_the_checks():
    """FmuSlaveBase.set_real / get_real cache the value references a master passes each step
    (a contiguous block of Real inputs is one slice assignment, any Real list one getter); the
    results and the finite-value and type checks are those of the per-value path."""
    from orchestrator.fmi.slave_support import FmuSlaveBase

    class Slave(FmuSlaveBase):
        def fmu_declare(self):
            V = Variable
            return [V("p", "parameter", "fixed", "Real", "m", 1.0, "a parameter"),
                    V("u1", "input", "continuous", "Real", "m", 0.0, "input 1"),
                    V("u2", "input", "continuous", "Real", "m", 0.0, "input 2"),
                    V("u3", "input", "continuous", "Real", "m", 0.0, "input 3"),
                    V("flag", "output", "discrete", "Boolean", None, False, "a flag"),
                    V("y1", "output", "continuous", "Real", "m", 0.0, "output 1"),
                    V("y2", "output", "continuous", "Real", "m", 0.0, "output 2")]

        def fmu_step(self, t, h):
            pass

    s = Slave(instance_name="fast")
    s.fmu_initialized = True
    r = s.refs
    block = [r["u1"], r["u2"], r["u3"]]
    for k in range(3):  # first call fills the cache, later calls take the fast path
        s.set_real(block, [1.0 + k, 2.0, 3.0])
        assert s.get_real(block) == [1.0 + k, 2.0, 3.0]
        assert s.fmu_error is None
    s.set_real(block, [1e308, 1e308, 1.0])          # finite values whose sum overflows
    assert s.get_real(block) == [1e308, 1e308, 1.0] and s.fmu_error is None
    s.set_real(block, [4.0, float("nan"), 6.0])     # a NaN in the block: rejected and named
    assert s.fmu_error is not None and "u2" in s.fmu_error
    assert s.get_real(block)[1] == 1e308             # the NaN was not stored
    s.fmu_error = None
    s.set_real([r["p"]], [2.0])                      # fixed parameter after init: refused
    assert s.fmu_error is not None and s.value("p") == 1.0
    s.fmu_error = None
    s.values[r["y1"]], s.values[r["y2"]] = 7.0, 8.0
    picks = [r["y2"], r["u1"], r["y1"]]              # not contiguous: a getter
    for _ in range(2):
        assert s.get_real(picks) == [8.0, 4.0, 7.0]
    assert s.get_real([r["flag"], r["y1"]]) == [0.0, 7.0]   # a Boolean reads 0.0 in getReal
    assert s.get_real([r["y1"]]) == [7.0]
