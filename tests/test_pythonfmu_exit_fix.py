"""The mend of PythonFMU's exit finalizer (orchestrator/fmi/pythonfmu_exit_fix.py) and the
host-side release of its interpreter guard (orchestrator.cosim.fmu_runner.release_pythonfmu_guard).

The defect is a use-after-free at process exit: PythonFMU 0.7.0's ELF finalizer resets a
``std::shared_ptr`` that C++ has already destroyed. The valgrind tests show the invalid access
with PythonFMU's own binary (so the check can fail) and its absence with the mended binary and
after the host released the guard; the unit tests pin down what the mend changes and when it
refuses.
"""
from __future__ import annotations

import shutil
import struct
import subprocess
import sys
import textwrap
from pathlib import Path
import pytest

pythonfmu = pytest.importorskip("pythonfmu")

from orchestrator.fmi.pythonfmu_exit_fix import (  # noqa: E402
    UNLOAD_SYMBOL, _file_offset, _function_address, patch_exit_finalizer)

SHIPPED = Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64" / "libpythonfmu-export.so"
pytestmark = pytest.mark.skipif(not SHIPPED.is_file() or not sys.platform.startswith("linux"),
                                reason="PythonFMU's linux64 binary is needed")


def _jmp_offset(data: bytes) -> int:
    import io

    from elftools.elf.elffile import ELFFile

    elf = ELFFile(io.BytesIO(data))
    off = _file_offset(elf, _function_address(elf, UNLOAD_SYMBOL))
    return off + (4 if data[off:off + 4] == b"\xf3\x0f\x1e\xfa" else 0)


def test_mend_replaces_only_the_tail_jump_of_the_exit_finalizer():
    data = SHIPPED.read_bytes()
    res = patch_exit_finalizer(data)
    assert res.status == "patched" and res.fixed, res.reason
    assert len(res.data) == len(data)
    diff = [i for i, (a, b) in enumerate(zip(data, res.data)) if a != b]
    pos = _jmp_offset(data)
    assert data[pos] == 0xE9  # the jmp rel32 it replaces
    assert diff and diff[0] == pos and diff[-1] < pos + 5  # nothing outside those 5 bytes
    assert res.data[pos:pos + 5] == b"\xc3\xcc\xcc\xcc\xcc"
    again = patch_exit_finalizer(res.data)
    assert again.status == "already patched" and again.data == res.data


def test_mend_leaves_code_it_does_not_recognise():
    data = SHIPPED.read_bytes()
    pos = _jmp_offset(data)
    (rel,) = struct.unpack_from("<i", data, pos + 1)
    elsewhere = data[:pos + 1] + struct.pack("<i", rel + 16) + data[pos + 5:]  # a jump to another PLT stub
    not_a_jump = data[:pos] + b"\x90" + data[pos + 1:]
    for bad, why in ((b"\x7fELF" + b"\0" * 60, "not a readable ELF"), (b"not an ELF file" * 10, "not a readable ELF"),
                     (elsewhere, "jumps to"), (not_a_jump, "not a tail jump")):
        res = patch_exit_finalizer(bad)
        assert res.status == "not patched" and not res.fixed and res.data == bad
        assert why in res.reason, res.reason


# ------------------------------------------------------------------------ valgrind, at exit

VALGRIND = shutil.which("valgrind")

BARE_SLAVE = '''
from pythonfmu import Fmi2Slave


class Bare(Fmi2Slave):
    def do_step(self, current_time, step_size):
        return True
'''

HOST = textwrap.dedent('''
    import sys
    from types import SimpleNamespace
    from fmpy.fmi2 import FMU2Slave
    s = FMU2Slave(guid="x", unzipDirectory=sys.argv[1], modelIdentifier="Bare", instanceName="b")
    s.instantiate()
    if sys.argv[2] == "release":  # what orchestrator.cosim.fmu_runner.FmuInstance.close does
        from orchestrator.cosim.fmu_runner import release_pythonfmu_guard
        s.fmi2FreeInstance(s.component)
        assert release_pythonfmu_guard(s.dll, SimpleNamespace(generationTool="PythonFMU 0.7.0"))
        s.freeLibrary()
    else:
        s.freeInstance()
    print("freed")
''')


def _bare_fmu_dir(root: Path, binary: bytes) -> Path:
    """An extracted PythonFMU FMU with a do-nothing slave (no numba, so valgrind is quick)."""
    (root / "binaries" / "linux64").mkdir(parents=True)
    (root / "resources").mkdir()
    (root / "binaries" / "linux64" / "Bare.so").write_bytes(binary)
    (root / "resources" / "bare_exit_slave.py").write_text(BARE_SLAVE)
    (root / "resources" / "slavemodule.txt").write_text("bare_exit_slave")
    return root


def _invalid_accesses_at_exit(tmp_path: Path, label: str, binary: bytes, mode: str) -> list[str]:
    """The valgrind reports of invalid memory accesses made from the library's code by a host
    that instantiates the FMU, frees it (``mode``) and exits; one line per report."""
    fmu = _bare_fmu_dir(tmp_path / label, binary)
    host = tmp_path / "host.py"
    host.write_text(HOST)
    log = tmp_path / f"valgrind_{label}.txt"
    proc = subprocess.run([VALGRIND, "--error-limit=no", "--num-callers=6", f"--log-file={log}",
                           sys.executable, str(host), str(fmu), mode],
                          capture_output=True, text=True, timeout=600,
                          env={"PATH": "/usr/bin:/bin", "PYTHONMALLOC": "malloc", "HOME": str(tmp_path),
                               "PYTHONPATH": str(Path(__file__).resolve().parents[1])})
    assert proc.returncode == 0 and "freed" in proc.stdout, proc.stdout + proc.stderr[-2000:]
    lines = [ln.split("== ", 1)[1] if "== " in ln else "" for ln in log.read_text().splitlines()]
    blocks, block = [], []
    for ln in lines + [""]:
        if ln.strip():
            block.append(ln.strip())
        elif block:
            blocks.append(block)
            block = []
    found = []
    for b in blocks:
        if not b[0].startswith("Invalid"):
            continue
        stack = [ln for ln in b[1:] if ln.startswith(("at ", "by "))]
        if any("Bare.so" in ln or "finalizePythonInterpreter" in ln for ln in stack[:3]):
            found.append(f"{b[0]} {stack[0]}")
    return found


@pytest.mark.slow
@pytest.mark.skipif(VALGRIND is None, reason="valgrind is not installed")
def test_exit_reads_freed_memory_only_without_the_mend(tmp_path):
    shipped = SHIPPED.read_bytes()
    found = _invalid_accesses_at_exit(tmp_path, "shipped", shipped, "free")
    assert any("finalizePythonInterpreter" in r for r in found), found  # the detector sees the defect
    assert _invalid_accesses_at_exit(tmp_path, "mended", patch_exit_finalizer(shipped).data, "free") == []
    # an unmended FMU in our host: FmuInstance.close releases the guard before exit
    assert _invalid_accesses_at_exit(tmp_path, "released", shipped, "release") == []
