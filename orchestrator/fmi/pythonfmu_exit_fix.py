"""Mend a use-after-free at process exit in PythonFMU's linux64 binary (libpythonfmu-export.so).

The defect (PythonFMU 0.7.0, source ``PySlaveInstance.cpp``): the library keeps its interpreter
guard in a global ``std::shared_ptr<PyState> pyState`` and resets it in a function marked
``__attribute__((destructor))`` (``onLibraryUnload`` -> ``finalizePythonInterpreter`` ->
``pyState = nullptr``). The library carries STB_GNU_UNIQUE symbols (from libstdc++ headers), so
glibc never unloads it on ``dlclose``: its destructors run only at process exit. There glibc
runs the ``__cxa_atexit`` handlers first, among them the C++ destructor of ``pyState``, which
frees its 128-byte control block, and then the ELF finalizers, among them ``onLibraryUnload``,
which decrements the use count inside that freed block. When glibc holds the freed chunk in a
doubly linked bin, the decrement corrupts its ``bk`` pointer and a later ``free`` aborts the
host with "corrupted double-linked list". Whether it aborts depends on the heap's history; the
invalid access itself happens at every exit (valgrind: "Invalid read of size 4 at
finalizePythonInterpreter ... inside a block of size 128 free'd ... by __run_exit_handlers").

The mend: the tail jump of ``onLibraryUnload`` to ``finalizePythonInterpreter`` becomes a
return. Nothing is lost: at exit the C++ destructor of ``pyState`` has already released the
guard (and, in a host where the FMU started Python itself, ``~PyState`` finalizes it), and
``dlclose`` never ran the finalizer anyway. ``finalizePythonInterpreter`` itself stays as it is
(it is exported and safe to call while ``pyState`` is alive). The win64 DLL is not touched: its
``DllMain`` detach runs before the CRT's static destructors, in the safe order.

The patch is applied only when the code is exactly the expected tail jump (an optional
``endbr64`` and ``jmp rel32``) to ``finalizePythonInterpreter`` or to its PLT stub; any other
binary (a PythonFMU release that changed this code) is left as it is, with the reason.
"""
from __future__ import annotations

import io
import struct
from dataclasses import dataclass

from elftools.common.exceptions import ELFError
from elftools.elf.elffile import ELFFile
from elftools.elf.relocation import RelocationSection

#: the finalizer that resets the freed shared_ptr: ``(anonymous namespace)::onLibraryUnload()``
UNLOAD_SYMBOL = "_ZN12_GLOBAL__N_115onLibraryUnloadEv"
FINALIZE_SYMBOL = "finalizePythonInterpreter"
_ENDBR64 = b"\xf3\x0f\x1e\xfa"
_JMP_REL32 = 0xE9
_RET_PAD = b"\xc3\xcc\xcc\xcc\xcc"  # ret; int3 x 4 (the 5 bytes of the jmp it replaces)


@dataclass(frozen=True)
class PatchResult:
    """``data``: the (possibly) patched library; ``status``: "patched", "already patched" or
    "not patched"; ``reason``: why not, or where the patch went."""

    data: bytes
    status: str
    reason: str

    @property
    def fixed(self) -> bool:
        return self.status in ("patched", "already patched")


def _file_offset(elf: ELFFile, vaddr: int) -> int | None:
    for seg in elf.iter_segments():
        if seg["p_type"] == "PT_LOAD" and seg["p_vaddr"] <= vaddr < seg["p_vaddr"] + seg["p_filesz"]:
            return vaddr - seg["p_vaddr"] + seg["p_offset"]
    return None


def _plt_target_symbol(elf: ELFFile, data: bytes, vaddr: int) -> str | None:
    """The symbol a PLT stub at ``vaddr`` jumps to: ``[endbr64] [bnd] jmp *disp32(%rip)`` whose
    GOT slot carries a JUMP_SLOT relocation; None if ``vaddr`` is not such a stub."""
    off = _file_offset(elf, vaddr)
    if off is None:
        return None
    code = data[off:off + 11]
    pos = 4 if code.startswith(_ENDBR64) else 0
    if code[pos:pos + 1] == b"\xf2":  # bnd prefix
        pos += 1
    if code[pos:pos + 2] != b"\xff\x25":
        return None
    (disp,) = struct.unpack_from("<i", code, pos + 2)
    slot = vaddr + pos + 6 + disp
    for sec in elf.iter_sections():
        if not isinstance(sec, RelocationSection):
            continue
        symtab = elf.get_section(sec["sh_link"])
        for rel in sec.iter_relocations():
            if rel["r_offset"] == slot and rel["r_info_sym"]:
                return symtab.get_symbol(rel["r_info_sym"]).name
    return None


def _function_address(elf: ELFFile, name: str) -> int | None:
    for section_name in (".symtab", ".dynsym"):
        sec = elf.get_section_by_name(section_name)
        if sec is None:
            continue
        syms = sec.get_symbol_by_name(name)
        if syms:
            return syms[0]["st_value"]
    return None


def patch_exit_finalizer(data: bytes) -> PatchResult:
    """Return PythonFMU's linux64 library ``data`` with ``onLibraryUnload``'s tail jump to
    ``finalizePythonInterpreter`` replaced by a return (see the module docstring)."""
    try:
        elf = ELFFile(io.BytesIO(data))
        if elf.elfclass != 64 or elf["e_machine"] != "EM_X86_64":
            return PatchResult(data, "not patched", "not an x86-64 ELF library")
        unload = _function_address(elf, UNLOAD_SYMBOL)
        if unload is None:
            return PatchResult(data, "not patched", f"no symbol {UNLOAD_SYMBOL} (stripped, or another PythonFMU)")
        finalize = _function_address(elf, FINALIZE_SYMBOL)
        off = _file_offset(elf, unload)
        if off is None:
            return PatchResult(data, "not patched", f"{UNLOAD_SYMBOL} lies outside the loaded segments")
        pos = off + (4 if data[off:off + 4] == _ENDBR64 else 0)
        if data[pos:pos + 5] == _RET_PAD:
            return PatchResult(data, "already patched", f"ret at file offset {pos:#x}")
        if data[pos] != _JMP_REL32:
            return PatchResult(data, "not patched", f"{UNLOAD_SYMBOL} is not a tail jump (byte {data[pos]:#04x})")
        (rel,) = struct.unpack_from("<i", data, pos + 1)
        target = unload + (pos - off) + 5 + rel
        if target != finalize and _plt_target_symbol(elf, data, target) != FINALIZE_SYMBOL:
            return PatchResult(data, "not patched", f"{UNLOAD_SYMBOL} jumps to {target:#x}, not {FINALIZE_SYMBOL}")
    except (ELFError, struct.error, IndexError, ValueError) as exc:
        return PatchResult(data, "not patched", f"not a readable ELF library ({exc})")
    patched = data[:pos] + _RET_PAD + data[pos + 5:]
    return PatchResult(patched, "patched", f"jmp {FINALIZE_SYMBOL} -> ret at file offset {pos:#x}")
