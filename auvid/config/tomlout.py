"""A log config written back as TOML, to edit: the tables a config file holds (as
:func:`~auvid.config.logconfig.load_config_table` reads them), with a comment beside each key
saying where its value came from.

``auvid inspect LOG --write-config cfg.toml`` writes the config a log gives itself this way
(:mod:`auvid.logs.readers.zeroconfig`); read back with ``--config`` it gives the same config.
Only what a config holds is written: strings, numbers, booleans, lists of them (``logs``, a
state space's matrices) and tables of them; a signal given as a table is written inline
(``theta = { source = "ATT:Pitch", scale = 0.0174 }``), other tables as tables of their own
(``[controller.params]``).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from typing import Any

__all__ = ["config_toml"]

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")
INLINE_TABLES = ("signals",)  # tables whose sub-tables are written inline


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string: JSON's escapes are TOML's
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(str(k))} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"a config holds no {type(v).__name__} ({v!r})")


def _comment(text: str | None) -> str:
    return "" if not text else "  # " + " ".join(text.split())


def _table(name: str, table: dict[str, Any], comments: dict[str, str], lines: list[str]) -> None:
    """``[name]`` with its keys; sub-tables after it as ``[name.sub]``."""
    lines += ["", f"[{name}]{_comment(comments.get(name))}"]
    subs = []
    for k, v in table.items():
        if isinstance(v, dict) and name not in INLINE_TABLES:
            subs.append((k, v))
            continue
        lines.append(f"{_key(k)} = {_value(v)}{_comment(comments.get(f'{name}.{k}'))}")
    for k, why in comments.items():  # what the config leaves to the law or the log
        head, _, key = k.partition(".")
        if head == name and key and key not in table and "." not in key:
            lines.append(f"# {key}: {' '.join(why.split())}")
    for k, v in subs:
        _table(f"{name}.{_key(k)}", v, comments, lines)


def config_toml(
    table: dict[str, Any], comments: dict[str, str] | None = None, header: Sequence[str] = ()
) -> str:
    """``table`` (a log config's tables) as TOML; ``comments`` by dotted key
    (``"signals.theta"``, ``"controller"`` for a table's header) go beside the keys, or as a
    comment line in their table for a key it does not hold; ``header`` lines open the file
    as comments."""
    notes = comments or {}
    lines = [f"# {' '.join(h.split())}" if h else "#" for h in header]
    for k, v in table.items():
        if not isinstance(v, dict):
            lines.append(f"{_key(k)} = {_value(v)}{_comment(notes.get(k))}")
    for k, v in table.items():
        if isinstance(v, dict):
            _table(_key(k), v, notes, lines)
    return "\n".join(lines).lstrip("\n") + "\n"
