"""FMU state bytes for fmi2(De)SerializeFMUstate in a format that cannot run code.

Vendored into every FMU as ``<core package>/_fmu_state.py`` next to ``_fmu_support.py``
(:mod:`.slave_support`): standard library and (lazily) numpy only, no relative or project imports.
"""
from __future__ import annotations

import json
import struct
from typing import Any

# --------------------------------------------------------------------------------------------
# FMU state bytes: a format that cannot run code
# --------------------------------------------------------------------------------------------
#
# fmi2DeSerializeFMUstate hands the FMU bytes from outside (a file, a network, another tool), so
# they are data, never code: no pickle. Layout (all integers little-endian):
#
#   8 bytes  magic b"FRBSTAT\0"
#   4 bytes  format version (uint32, STATE_VERSION)
#   8 bytes  header length H (uint64)
#   8 bytes  data length D (uint64)
#   H bytes  header: UTF-8 JSON, the tree of the state (see _encode_node)
#   D bytes  data: the raw little-endian buffers of the arrays and byte strings, back to back
#
# The total must be exactly 28 + H + D bytes. Header nodes are {"t": tag, ...}: "n" None,
# "b" bool, "i" int, "f" float (as float.hex, so NaN/inf and every bit survive), "c" complex,
# "s" str, "l" list, "u" tuple, "d" dict (keys and values as node lists), "y" bytes and "a" a
# numpy array (dtype from a whitelist, shape, offset and length into the data); a numpy scalar is
# a 0-d array with "scalar": true. Every offset, length, shape, nesting depth and count is
# checked before anything is allocated; anything else is a StateFormatError.

STATE_MAGIC = b"FRBSTAT\0"
STATE_VERSION = 1
_STATE_PREFIX = 28
#: dtypes a state may hold (little-endian only; no object or structured dtypes)
STATE_DTYPES = ("|b1", "|i1", "|u1", "<i2", "<u2", "<i4", "<u4", "<i8", "<u8", "<f4", "<f8", "<c8", "<c16")
STATE_MAX_DEPTH = 32
STATE_MAX_NODES = 1_000_000
STATE_MAX_HEADER = 64 * 2 ** 20


class StateFormatError(ValueError):
    """Serialized FMU state bytes that are not a valid state of this format."""


def _np():
    import numpy as np  # lazily: numpy is only needed when a state holds arrays

    return np


def _encode_node(obj, data: bytearray, depth: int = 0):
    if depth > STATE_MAX_DEPTH:
        raise StateFormatError(f"state nested deeper than {STATE_MAX_DEPTH}")
    if obj is None:
        return {"t": "n"}
    if isinstance(obj, bool):
        return {"t": "b", "v": obj}
    if isinstance(obj, int) and type(obj).__module__ == "builtins":
        return {"t": "i", "v": str(int(obj))}
    if isinstance(obj, float) and type(obj) is float:
        return {"t": "f", "v": obj.hex()}
    if isinstance(obj, complex) and type(obj) is complex:
        return {"t": "c", "v": [obj.real.hex(), obj.imag.hex()]}
    if isinstance(obj, str):
        return {"t": "s", "v": str(obj)}
    if isinstance(obj, (bytes, bytearray)):
        off = len(data)
        data += bytes(obj)
        return {"t": "y", "off": off, "len": len(obj)}
    if isinstance(obj, list):
        return {"t": "l", "v": [_encode_node(x, data, depth + 1) for x in obj]}
    if isinstance(obj, tuple):
        return {"t": "u", "v": [_encode_node(x, data, depth + 1) for x in obj]}
    if isinstance(obj, dict):
        return {"t": "d", "k": [_encode_node(k, data, depth + 1) for k in obj],
                "v": [_encode_node(v, data, depth + 1) for v in obj.values()]}
    np = _np()
    if isinstance(obj, (np.ndarray, np.generic)):
        scalar = isinstance(obj, np.generic)
        a = np.asarray(obj)
        dt = a.dtype.newbyteorder("<") if a.dtype.byteorder not in ("|", "<", "=") else a.dtype
        dt = np.dtype(dt.str.replace("=", "<"))
        if dt.str not in STATE_DTYPES:
            raise StateFormatError(f"arrays of dtype {a.dtype} cannot be saved in an FMU state")
        raw = np.ascontiguousarray(a, dtype=dt).tobytes()
        off = len(data)
        data += raw
        node = {"t": "a", "dtype": dt.str, "shape": list(a.shape), "off": off, "len": len(raw)}
        if scalar:
            node["scalar"] = True
        return node
    if isinstance(obj, float):  # float subclasses (numpy handled above)
        return {"t": "f", "v": float(obj).hex()}
    if isinstance(obj, int):
        return {"t": "i", "v": str(int(obj))}
    raise StateFormatError(f"a {type(obj).__name__} cannot be saved in an FMU state")


def encode_state(state) -> bytes:
    """``state`` (None, bool, int, float, complex, str, bytes, numpy arrays and scalars, and
    lists, tuples and dicts of them) as bytes of the format above."""

    data = bytearray()
    header = json.dumps(_encode_node(state, data), separators=(",", ":")).encode("utf-8")
    return b"".join((STATE_MAGIC, struct.pack("<IQQ", STATE_VERSION, len(header), len(data)),
                     header, bytes(data)))


class _Decoder:
    def __init__(self, data: memoryview):
        self.data = data
        self.nodes = 0

    def _span(self, node, what):
        off, n = node.get("off"), node.get("len")
        if not (type(off) is int and type(n) is int and 0 <= off and 0 <= n and off + n <= len(self.data)):
            raise StateFormatError(f"{what}: offset {off!r} / length {n!r} outside the {len(self.data)} data bytes")
        return off, n

    def node(self, node, depth=0):
        self.nodes += 1
        if self.nodes > STATE_MAX_NODES:
            raise StateFormatError(f"more than {STATE_MAX_NODES} nodes")
        if depth > STATE_MAX_DEPTH:
            raise StateFormatError(f"nested deeper than {STATE_MAX_DEPTH}")
        if not isinstance(node, dict):
            raise StateFormatError(f"a node must be an object, got {type(node).__name__}")
        t = node.get("t")
        v = node.get("v")
        if t == "n":
            return None
        if t == "b" and type(v) is bool:
            return v
        if t == "i" and type(v) is str and 0 < len(v) <= 40:
            try:
                return int(v)
            except ValueError:
                pass
        if t == "f" and type(v) is str and len(v) <= 40:
            try:
                return float.fromhex(v)
            except ValueError:
                pass
        if t == "c" and type(v) is list and len(v) == 2 and all(type(x) is str and len(x) <= 40 for x in v):
            try:
                return complex(float.fromhex(v[0]), float.fromhex(v[1]))
            except ValueError:
                pass
        if t == "s" and type(v) is str:
            return v
        if t in ("l", "u") and type(v) is list:
            items = [self.node(x, depth + 1) for x in v]
            return items if t == "l" else tuple(items)
        if t == "d" and type(v) is list and type(node.get("k")) is list and len(node["k"]) == len(v):
            out = {}
            for k, x in zip(node["k"], v):
                key = self.node(k, depth + 1)
                try:
                    hash(key)
                except TypeError:
                    raise StateFormatError("a dict key is not hashable") from None
                out[key] = self.node(x, depth + 1)
            return out
        if t == "y":
            off, n = self._span(node, "bytes")
            return bytes(self.data[off:off + n])
        if t == "a":
            dtype, shape = node.get("dtype"), node.get("shape")
            if dtype not in STATE_DTYPES:
                raise StateFormatError(f"array dtype {dtype!r} is not allowed")
            if not (type(shape) is list and len(shape) <= 32 and all(type(d) is int and d >= 0 for d in shape)):
                raise StateFormatError(f"array shape {shape!r} is invalid")
            off, n = self._span(node, "array")
            np = _np()
            dt = np.dtype(dtype)
            count = 1
            for d in shape:
                count *= d
            if count * dt.itemsize != n:
                raise StateFormatError(f"array of shape {tuple(shape)} and dtype {dtype} needs "
                                       f"{count * dt.itemsize} bytes, the state gives {n}")
            a = np.frombuffer(self.data[off:off + n], dtype=dt, count=count).reshape(shape)
            a = a.astype(dt.newbyteorder("="), copy=True)  # native order, writable, own memory
            if node.get("scalar") is True:
                if a.ndim:
                    raise StateFormatError("a numpy scalar must have shape ()")
                return a[()]
            return a
        raise StateFormatError(f"invalid node {str(node)[:80]}")


def decode_state(blob) -> Any:
    """The state saved by :func:`encode_state`; StateFormatError (a ValueError) for anything that
    is not exactly such bytes. Never runs code: JSON and raw buffers only."""

    if not isinstance(blob, (bytes, bytearray, memoryview)):
        raise StateFormatError(f"state bytes expected, got {type(blob).__name__}")
    blob = memoryview(blob).cast("B")
    if len(blob) < _STATE_PREFIX or bytes(blob[:8]) != STATE_MAGIC:
        raise StateFormatError("not a frb-cosim FMU state (bad magic number)")
    version, hlen, dlen = struct.unpack("<IQQ", blob[8:_STATE_PREFIX])
    if version != STATE_VERSION:
        raise StateFormatError(f"state format version {version} is not supported (this FMU reads {STATE_VERSION})")
    if hlen > STATE_MAX_HEADER or _STATE_PREFIX + hlen + dlen != len(blob):
        raise StateFormatError(f"state length {len(blob)} does not match its header ({hlen} + {dlen} bytes)")
    try:
        header = json.loads(bytes(blob[_STATE_PREFIX:_STATE_PREFIX + hlen]).decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise StateFormatError(f"state header is not valid JSON: {exc}") from None
    return _Decoder(blob[_STATE_PREFIX + hlen:]).node(header)
