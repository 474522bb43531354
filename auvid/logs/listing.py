"""The numeric fields a message holds, for ``auvid inspect``: each field's path as a
``[signals]`` source takes it (``/imu/data:angular_velocity.y``), its type and one sample
value, so that a config can be written from the listing alone, without the message
definitions.

Types come from the ROS 2 message definition embedded in the file (``ros2msg`` schemas:
``float64``, ``int32``, ...); for JSON and protobuf messages, from the decoded value
(``float``, ``int``). Arrays of up to :data:`ARRAY_ELEMENTS` numbers are listed element by
element (``data[2]``); a longer one is listed once, with the range of its indices
(``orientation_covariance[0..8]``). A quaternion (fields x, y, z, w) is listed once more as a
whole, of type :data:`QUATERNION`, its sample the pitch (rad) that
``transform = "pitch_from_quaternion"`` makes of it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from auvid.logs.fields import field_names

__all__ = ["FieldInfo", "numeric_fields", "ros2_field_types", "ARRAY_ELEMENTS", "MAX_FIELDS"]

ARRAY_ELEMENTS = 8  # a fin array of up to eight fins is listed fin by fin
MAX_FIELDS = 200  # per topic: a message with more is listed up to here, and says so
MAX_DEPTH = 12
QUATERNION = "quaternion (pitch, rad)"
_NUMERIC = {
    "byte",
    "char",
    "float32",
    "float64",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
}


@dataclass(frozen=True)
class FieldInfo:
    """One numeric field: ``source`` as ``[signals]`` takes it, its type, a sample value (the
    first message's), and how many array elements the entry stands for (1 for a scalar)."""

    source: str
    type: str
    sample: float | int | None
    elements: int = 1

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"source": self.source, "type": self.type, "sample": self.sample}
        if self.elements != 1:
            out["elements"] = self.elements
        return out


def _norm(name: str) -> str:
    """``geometry_msgs/msg/Pose`` and ``geometry_msgs/Pose`` alike: ``geometry_msgs/Pose``."""
    return name.replace("/msg/", "/")


def ros2_field_types(schema_name: str, text: str) -> dict[str, dict[str, str]]:
    """The declared type of every field of every message in a ``ros2msg`` schema: message
    type -> field -> type as written (``float64[9]``, ``Point``, ``std_msgs/Header``)."""
    out: dict[str, dict[str, str]] = {}
    for i, section in enumerate(re.split(r"^=+\s*$", text, flags=re.M)):
        name = _norm(schema_name) if i == 0 else None
        fields: dict[str, str] = {}
        for line in section.splitlines():
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            if line.startswith("MSG:"):
                name = _norm(line[4:].strip())
                continue
            parts = line.split()
            if len(parts) < 2 or "=" in parts[1] or (len(parts) > 2 and parts[2].startswith("=")):
                continue  # not a field, or a constant
            fields[parts[1]] = parts[0]
        if name is not None:
            out[name] = fields
    return out


def _base(ftype: str) -> str:
    """The element type of a declared type: ``float64[9]`` -> ``float64``."""
    return re.sub(r"\[[^\]]*\]$", "", ftype).split("<=")[0]


def _resolve(ftype: str, parent: str | None) -> str:
    """The full name of a nested message type as the schema's sections name it."""
    base = _norm(_base(ftype))
    if "/" in base:
        return base
    if base == "Header":
        return "std_msgs/Header"
    pkg = parent.split("/")[0] if parent and "/" in parent else ""
    return f"{pkg}/{base}" if pkg else base


def _number(v: Any) -> float | int | None:
    """A numeric value as JSON can hold it (an integer stays one), or None."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        return None
    if isinstance(v, int):
        return int(v)
    return float(v)


def _children(obj: Any) -> list[tuple[str, Any]]:
    if isinstance(obj, dict):
        return [(str(k), v) for k, v in obj.items()]
    out = []
    for name in field_names(obj):
        try:
            out.append((name, getattr(obj, name)))
        except AttributeError:
            continue
    return out


def _is_message(obj: Any) -> bool:
    return isinstance(obj, dict) or (
        not isinstance(obj, str | bytes | int | float | list | tuple) and bool(_children(obj))
    )


def _quaternion_pitch(obj: Any) -> float | None:
    from auvid.errors import LogError
    from auvid.logs.fields import pitch_from_quaternion

    names = {n for n, _ in _children(obj)}
    if not {"x", "y", "z", "w"} <= names:
        return None
    try:
        return pitch_from_quaternion(obj, "inspect")
    except LogError:
        return None


def numeric_fields(
    obj: Any,
    topic: str,
    types: dict[str, dict[str, str]] | None = None,
    root_type: str | None = None,
) -> tuple[list[FieldInfo], bool]:
    """The numeric fields of a decoded message of ``topic``; and whether the listing was cut
    at :data:`MAX_FIELDS`."""
    out: list[FieldInfo] = []
    types = types or {}

    def add(path: str, ftype: str, sample: float | int | None, elements: int = 1) -> bool:
        if len(out) >= MAX_FIELDS:
            return False
        out.append(FieldInfo(f"{topic}:{path}", ftype, sample, elements))
        return True

    def walk(node: Any, prefix: str, mtype: str | None, depth: int) -> bool:
        if depth > MAX_DEPTH:
            return True
        declared = types.get(mtype or "", {})
        pitch = _quaternion_pitch(node)
        if prefix and pitch is not None:
            if not add(prefix, QUATERNION, pitch):
                return False
        for name, value in _children(node):
            path = f"{prefix}.{name}" if prefix else name
            ftype = declared.get(name)
            if isinstance(value, list | tuple | bytes | bytearray) or (
                hasattr(value, "__len__")
                and hasattr(value, "__getitem__")
                and not isinstance(value, str | dict)
                and not _is_message(value)
            ):
                if not array(value, path, ftype, mtype, depth):
                    return False
                continue
            x = _number(value)
            if x is not None:
                kind = ftype or type(value).__name__
                if ftype is not None and _base(ftype) not in _NUMERIC:
                    kind = type(value).__name__
                if not add(path, kind, x):
                    return False
            elif _is_message(value):
                sub = _resolve(ftype, mtype) if ftype else None
                if not walk(value, path, sub, depth + 1):
                    return False
        return True

    def array(value: Any, path: str, ftype: str | None, mtype: str | None, depth: int) -> bool:
        items = list(value)
        n = len(items)
        if n == 0:
            return True
        elem = _base(ftype) if ftype else type(items[0]).__name__
        if _number(items[0]) is not None:
            kind = f"{elem}[{n}]" if ftype is None or "[]" in ftype else ftype
            if n <= ARRAY_ELEMENTS:
                return all(add(f"{path}[{i}]", elem, _number(v)) for i, v in enumerate(items))
            return add(f"{path}[0..{n - 1}]", kind, _number(items[0]), n)
        if _is_message(items[0]):
            sub = _resolve(ftype, mtype) if ftype else None
            at = f"{path}[0]" if n == 1 else f"{path}[0..{n - 1}]"
            return walk(items[0], at, sub, depth + 1)
        return True

    complete = walk(obj, "", _norm(root_type) if root_type else None, 0)
    return out, not complete
