"""A small TOML writer for the value types scenarios use (tomllib only reads)."""

from __future__ import annotations

import datetime
import math
from typing import Any

_ESCAPES = {"\\": "\\\\", '"': '\\"', "\n": "\\n", "\t": "\\t", "\r": "\\r"}


def _unicode_escape(ch: str) -> str:
    code = ord(ch)
    return f"\\u{code:04x}" if code <= 0xFFFF else f"\\U{code:08x}"


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"cannot write {v!r} to TOML")
        return repr(v)
    if isinstance(v, str):
        return (
            '"' + "".join(_ESCAPES.get(ch, ch if ch.isprintable() else _unicode_escape(ch)) for ch in v) + '"'
        )
    if isinstance(v, (datetime.date, datetime.time)):
        return v.isoformat()
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps(doc: dict, _prefix: str = "") -> str:
    """TOML text of a nested dict of scalars, lists and tables (lists of tables as [[a.b]])."""
    lines: list[str] = []
    scalars = {k: v for k, v in doc.items() if not isinstance(v, dict) and not _is_table_list(v)}
    tables = {k: v for k, v in doc.items() if isinstance(v, dict)}
    table_lists = {k: v for k, v in doc.items() if _is_table_list(v)}
    for k, v in scalars.items():
        lines.append(f"{k} = {_value(v)}")
    for k, v in tables.items():
        name = f"{_prefix}{k}"
        body = dumps(v, name + ".").strip("\n")
        if any(not isinstance(x, dict) and not _is_table_list(x) for x in v.values()) or not v:
            lines += ["", f"[{name}]"]
        if body:
            lines.append(body)
    for k, items in table_lists.items():
        for item in items:
            lines += ["", f"[[{_prefix}{k}]]", dumps(item, f"{_prefix}{k}.").rstrip("\n")]
    return "\n".join(lines).strip("\n") + "\n"


def _is_table_list(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)
