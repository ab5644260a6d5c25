"""numba cache entries stamped with every source a kernel is compiled from, not its own file alone.

numba's on-disk cache (``cache=True``) stamps each entry with the contents of the file that
defines the kernel. A kernel that calls kernels or reads constants of other modules has their
code and values compiled into it, so a change in those files alone leaves an entry that numba
still loads: old constants or old callee code, and no error (e.g. a new layout constant in
fmu_bearing/ring/state.py, and cached kernels of orchestrator/reference/kernels.py that read the
parameters at the old offsets).

:func:`register_source_tree` (owner, sources) makes every cached kernel defined under ``owner``
(a directory or a file) stamp its entries with a SHA-256 over ``sources`` as well (directories:
every ``.py`` file below them); a change to any of them recompiles those kernels at their next
use. It puts :class:`SourceTreeLocator` first in numba's list of cache locators; the locator
wraps the one numba would have chosen and keeps its cache directory. Call it before the kernels
are decorated (a package's ``__init__``, the top of a module). With a numba whose caching
internals differ (``numba.core.caching.CacheImpl._locator_classes``) it returns False and numba
behaves as before. The digests are taken once per process.
"""
from __future__ import annotations

import hashlib
import os
from typing import Iterable, Optional

try:
    from numba.core.caching import CacheImpl as _CacheImpl
    from numba.core.caching import _CacheLocator as _Base

    _LOCATORS = _CacheImpl._locator_classes
except (ImportError, AttributeError):  # another numba: no stamping
    _LOCATORS = None
    _Base = object

#: (owner path, is a directory, sources) registered in this process
_TREES: list[tuple[str, bool, tuple[str, ...]]] = []
_DIGESTS: dict[tuple[str, ...], str] = {}


def _real(path: str) -> str:
    return os.path.realpath(os.path.abspath(path))


def _py_files(path: str) -> Iterable[str]:
    if os.path.isfile(path):
        yield path
        return
    for root, dirs, files in os.walk(path):
        dirs[:] = sorted(d for d in dirs if d not in ("__pycache__", "tests"))
        for f in sorted(files):
            if f.endswith(".py"):
                yield os.path.join(root, f)


def source_digest(sources: tuple[str, ...]) -> str:
    """SHA-256 (hex) over the relative names and contents of the ``.py`` files of ``sources``."""
    digest = _DIGESTS.get(sources)
    if digest is None:
        h = hashlib.sha256()
        for src in sources:
            for f in _py_files(src):
                with open(f, "rb") as fh:
                    data = fh.read()
                name = os.path.relpath(f, os.path.dirname(src)).encode()
                h.update(name + b"\0" + len(data).to_bytes(8, "little") + data)
        digest = _DIGESTS[sources] = h.hexdigest()
    return digest


def _sources_for(py_file: str) -> Optional[tuple[str, ...]]:
    path = _real(py_file)
    for owner, is_dir, sources in _TREES:
        if path == owner or (is_dir and path.startswith(owner + os.sep)):
            return sources
    return None


class SourceTreeLocator(_Base):
    """numba cache locator: the locator numba would choose, with ``sources``' digest added to
    its source stamp (see the module docstring)."""

    frb_source_tree = True  # every copy of this module (vendored packages) skips the others

    def __init__(self, inner, sources: tuple[str, ...]):
        self._inner = inner
        self._sources = sources

    def ensure_cache_path(self):
        self._inner.ensure_cache_path()

    def get_cache_path(self):
        return self._inner.get_cache_path()

    def get_source_stamp(self):
        return (self._inner.get_source_stamp(), source_digest(self._sources))

    def get_disambiguator(self):
        return self._inner.get_disambiguator()

    @classmethod
    def from_function(cls, py_func, py_file):
        sources = _sources_for(py_file)
        if sources is None:
            return None
        for other in _LOCATORS:
            if getattr(other, "frb_source_tree", False):
                continue
            inner = other.from_function(py_func, py_file)
            if inner is not None:
                return cls(inner, sources)
        return None


def register_source_tree(owner: str, sources: Iterable[str]) -> bool:
    """Stamp the cache entries of the kernels defined under ``owner`` (directory or file) with
    the digest of ``sources`` (directories or files). Returns whether stamping is active."""
    if _LOCATORS is None:
        return False
    owner = _real(owner)
    _TREES.append((owner, os.path.isdir(owner), tuple(_real(s) for s in sources)))
    if SourceTreeLocator not in _LOCATORS:
        _LOCATORS.insert(0, SourceTreeLocator)
    return True
