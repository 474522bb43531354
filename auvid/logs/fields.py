"""Field paths into decoded messages (``orientation.y``, ``data[2]``) and signal transforms."""

from __future__ import annotations

import math
import re
from typing import Any

from auvid.errors import LogError, show

__all__ = ["parse_path", "resolve", "field_names", "pitch_from_quaternion", "to_float"]

_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


def parse_path(path: str) -> list[str | int]:
    """``"pose.orientation.y"`` -> ["pose", "orientation", "y"]; ``"data[2]"`` -> ["data", 2]."""
    out: list[str | int] = []
    for part in path.split("."):
        pos = 0
        for m in _TOKEN.finditer(part):
            if m.start() != pos:
                raise LogError(f"field path {path!r}: cannot parse {part!r}")
            out.append(m.group(1) if m.group(1) else int(m.group(2)))
            pos = m.end()
        if pos != len(part) or not part:
            raise LogError(f"field path {path!r}: cannot parse {part!r}; use a.b[2].c")
    return out


def field_names(obj: Any) -> list[str]:
    """The fields an object (ROS 2 message, dict) has, for error messages."""
    if isinstance(obj, dict):
        return [str(k) for k in obj]
    descriptor = getattr(obj, "DESCRIPTOR", None)  # protobuf messages
    if descriptor is not None and hasattr(descriptor, "fields"):
        return [f.name for f in descriptor.fields]
    slots = getattr(obj, "__slots__", None)
    if slots:
        return [s.lstrip("_") for s in slots]
    return [k for k in vars(obj) if not k.startswith("_")] if hasattr(obj, "__dict__") else []


def resolve(obj: Any, tokens: list[str | int], where: str) -> Any:
    """Walk ``tokens`` into ``obj``; a missing step names the fields that exist there."""
    cur = obj
    walked = ""
    for tok in tokens:
        if isinstance(tok, int):
            try:
                cur = cur[tok]
            except (IndexError, TypeError, KeyError):
                size = len(cur) if hasattr(cur, "__len__") else 0
                raise LogError(
                    f"{where}: {walked or 'message'}[{tok}] is out of range (length {size})"
                ) from None
            walked += f"[{tok}]"
            continue
        if isinstance(cur, dict):
            found = tok in cur
            nxt = cur.get(tok)
        else:
            found = hasattr(cur, tok)
            nxt = getattr(cur, tok, None)
        if not found:
            names = field_names(cur)
            raise LogError(
                f"{where}: no field {tok!r} in {walked or 'the message'}; it has: "
                f"{', '.join(names) if names else '(no fields)'}"
            )
        cur = nxt
        walked = f"{walked}.{tok}" if walked else tok
    return cur


def _get(obj: Any, name: str) -> Any:
    return obj[name] if isinstance(obj, dict) else getattr(obj, name)


def pitch_from_quaternion(qt: Any, where: str) -> float:
    """ZYX Euler pitch of a quaternion (x, y, z, w): asin(2 (w y - z x)), rad; NaN when the
    quaternion has no direction (all zero, or a component infinite or NaN)."""
    try:
        x, y, z, w = (to_float(_get(qt, k), where) for k in ("x", "y", "z", "w"))
    except (KeyError, AttributeError, TypeError, ValueError, LogError):
        raise LogError(
            f"{where}: pitch_from_quaternion needs a quaternion with numbers x, y, z, w; point "
            "the source at it, e.g. '/imu/data:orientation'"
        ) from None
    if not all(math.isfinite(c) for c in (x, y, z, w)):
        return math.nan
    m = max(abs(x), abs(y), abs(z), abs(w))
    if m == 0:
        return math.nan
    x, y, z, w = x / m, y / m, z / m, w / m  # no overflow for any finite magnitude
    s = 2.0 * (w * y - z * x) / (x * x + y * y + z * z + w * w)
    return math.asin(max(-1.0, min(1.0, s)))


def to_float(value: Any, where: str) -> float:
    """A field's value as a float; booleans and text are refused (they are not signals)."""
    kind = type(value).__name__
    if isinstance(value, bool):
        raise LogError(
            f"{where}: value {value} is a boolean, not a number; point the source at a numeric "
            "field"
        )
    try:
        return float(value)
    except OverflowError:
        raise LogError(
            f"{where}: value {show(value)} ({kind}) is too large for a number; point the source "
            "at a numeric field"
        ) from None
    except (TypeError, ValueError):
        raise LogError(
            f"{where}: value {str(value)[:40]!r} ({kind}) is not a number; point the source at a "
            "numeric field"
        ) from None
