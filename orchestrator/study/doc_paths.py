"""Paths into a parsed TOML document, as study files name the values they vary
(``components.rotor.parameters.unbalance_scale``, ``shaft.elements[2].outer_diameter``)."""
from __future__ import annotations

import re

_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_\-]*)((?:\[\d+\])*)$")


def parse_path(text: str, where: str) -> tuple:
    """'unbalance[0].magnitude' -> ('unbalance', 0, 'magnitude')."""
    out: list = []
    if not text:
        raise ValueError(f"{where}: empty path after ':'")
    for seg in text.split("."):
        m = _SEGMENT.match(seg)
        if not m:
            raise ValueError(f"{where}: {seg!r} in {text!r} is not a key or key[index]")
        out.append(m.group(1))
        out += [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
    return tuple(out)


def format_path(path: tuple) -> str:
    s = ""
    for p in path:
        s += f"[{p}]" if isinstance(p, int) else (("." if s else "") + p)
    return s


def get_path(doc, path: tuple, where: str):
    node = doc
    for i, p in enumerate(path):
        here = format_path(path[:i + 1])
        if isinstance(p, int):
            if not isinstance(node, list):
                raise ValueError(f"{where}: {format_path(path[:i])} is not an array (cannot take [{p}])")
            if p >= len(node):
                raise ValueError(f"{where}: {here} does not exist ({format_path(path[:i])} has {len(node)} entries)")
            node = node[p]
        else:
            if not isinstance(node, dict) or p not in node:
                keys = ", ".join(node) if isinstance(node, dict) else "none: not a table"
                raise ValueError(f"{where}: {here} does not exist (keys there: {keys})")
            node = node[p]
    return node


def set_path(doc, path: tuple, value) -> None:
    node = doc
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
