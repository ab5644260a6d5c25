"""TOML text for the files the tools write (a study run's system file, an imported SSP system).

:func:`dump_toml` writes a parsed document back (``tomllib.loads(dump_toml(d)) == d`` for the
documents tomllib produces, dates excepted); :func:`key` and :func:`value` are its parts.
"""
from __future__ import annotations

import json
import math
import re

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def key(k: str) -> str:
    """One key part: bare if TOML allows it, else a quoted string."""
    return k if _BARE_KEY.match(k) else json.dumps(k)


def value(v, *, finite: bool = False) -> str:
    """A TOML value (bool, int, float, str, list/tuple, dict as inline table); ``finite``:
    refuse NaN and infinities instead of writing ``nan`` / ``inf``."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            if finite:
                raise ValueError(f"{v!r} cannot be written to a system file")
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # JSON string escapes are valid TOML basic-string escapes
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(value(x, finite=finite) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{key(k)} = {value(x, finite=finite)}" for k, x in v.items()) + "}"
    raise ValueError(f"cannot write {type(v).__name__} value {v!r} as TOML")


def dump_toml(doc: dict) -> str:
    """Serialize a parsed TOML document (tables, arrays of tables, scalars, arrays) back to TOML."""
    lines: list[str] = []
    _dump_table(doc, (), lines)
    return "\n".join(lines).strip() + "\n"


def _is_table_array(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _dump_table(table: dict, prefix: tuple, lines: list) -> None:
    for k, v in table.items():
        if not isinstance(v, dict) and not _is_table_array(v):
            lines.append(f"{key(k)} = {value(v)}")
    for k, v in table.items():
        name = prefix + (k,)
        if isinstance(v, dict):
            lines += ["", "[" + ".".join(key(x) for x in name) + "]"]
            _dump_table(v, name, lines)
        elif _is_table_array(v):
            for item in v:
                lines += ["", "[[" + ".".join(key(x) for x in name) + "]]"]
                _dump_table(item, name, lines)
