"""A ULog's definitions (FORMAT, INFO, PARAMETER, flag bits, ADD_LOGGED_MSG) parsed as pyulog
parses them, the same exceptions for the same bytes, and each format flattened into the
fixed-size layout a subscription's DATA messages have."""

from __future__ import annotations

import struct
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from auvid.errors import LogError
from auvid.logs.readers.ulog.records import (
    CORRUPT_SIZE,
    MAX_FORMAT_DEPTH,
    MAX_MESSAGE_BYTES,
    TYPE_B,
    TYPE_F,
    TYPE_I,
    TYPE_M,
    TYPE_P,
    TYPE_Q,
    TYPES,
    FieldData,
    MessageFormat,
    Subscription,
    Unhandled,
    utf8,
)

# --- the definitions, parsed as pyulog parses them (the same exceptions for the same bytes)


def _parse_format(data: bytes) -> MessageFormat:
    parts = utf8(data).split(":")
    name = parts[0]
    fields = [_field_type(t) for t in parts[1].split(";") if len(t) > 0]
    return MessageFormat(name, fields)


def _field_type(text: str) -> tuple[str, int, str]:
    words = text.split(" ")
    type_str, name = words[0], words[1]
    a = type_str.find("[")
    if a == -1:
        return type_str, 0, name
    b = type_str.find("]")
    size = int(type_str[a + 1 : b])
    if size < 0 or size > 0xFFFF:
        raise ValueError(f"invalid array size: {size}")
    return type_str[:a], size, name


def parse_info(data: bytes) -> tuple[str, str, Any]:
    """An INFO (or PARAMETER) body: (type, key, value)."""
    (key_len,) = struct.unpack("<B", data[0:1])
    words = utf8(data[1 : 1 + key_len]).split(" ")
    type_str, key = words[0], words[1]
    rest = data[1 + key_len :]
    value: Any
    if type_str.startswith("char["):
        value = utf8(rest)
    elif type_str in TYPES:
        (value,) = struct.unpack("<" + TYPES[type_str][0], rest)
    else:
        value = rest
    return type_str, key, value


@dataclass
class DefinitionState:
    """What the messages before the data say, and what the data section adds."""

    formats: dict[str, MessageFormat] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)
    info_types: dict[str, str] = field(default_factory=dict)
    multiple: dict[str, list[list[Any]]] = field(default_factory=dict)
    multiple_types: dict[str, str] = field(default_factory=dict)
    initial: dict[str, Any] = field(default_factory=dict)
    defaults: dict[int, dict[str, Any]] = field(default_factory=dict)
    compat: list[int] = field(default_factory=lambda: [0] * 8)
    incompat: list[int] = field(default_factory=lambda: [0] * 8)
    appended: list[int] = field(default_factory=list)

    def add_multiple(self, data: bytes) -> None:
        (continued,) = struct.unpack("<B", data[0:1])
        type_str, key, value = parse_info(data[1:])
        if key in self.multiple:
            if continued:
                self.multiple[key][-1].append(value)
            else:
                self.multiple[key].append([value])
        else:
            self.multiple[key] = [[value]]
            self.multiple_types[key] = type_str

    def add_default(self, data: bytes) -> None:
        (kinds,) = struct.unpack("<B", data[0:1])
        _, key, value = parse_info(data[1:])
        while kinds:  # each bit a kind of default, keyed as pyulog keys it (the bit's value - 1)
            bit = kinds & (~kinds + 1)
            kinds ^= bit
            self.defaults.setdefault(bit - 1, {})[key] = value


def _flag_bits(path: Path, data: bytes, state: DefinitionState) -> None:
    state.compat = list(struct.unpack("<" + "B" * 8, data[0:8]))
    state.incompat = list(struct.unpack("<" + "B" * 8, data[8:16]))
    offsets = list(struct.unpack("<" + "Q" * 3, data[16 : 16 + 3 * 8]))
    while offsets and offsets[-1] == 0:
        offsets.pop()
    state.appended = offsets
    if state.incompat[0] & ~1 or any(state.incompat[1:]):
        raise LogError(
            f"{path}: not a readable ULog file (ULogIncompatibleFlagException: Unknown "
            "incompatible flag set: cannot parse the log)"
        )


def read_definitions(path: Path, mm: Any, offs: list[int], state: DefinitionState) -> None:
    """The messages before the first ADD_LOGGED_MSG or LOGGING message."""
    for at in offs:
        size = mm[at] | (mm[at + 1] << 8)
        kind = mm[at + 2]
        data = bytes(mm[at + 3 : at + 3 + size])
        try:
            if kind == TYPE_I:
                type_str, key, value = parse_info(data)
                state.info[key] = value
                state.info_types[key] = type_str
            elif kind == TYPE_M:
                state.add_multiple(data)
            elif kind == TYPE_F:
                fmt = _parse_format(data)
                state.formats[fmt.name] = fmt
            elif kind == TYPE_P:
                _, key, value = parse_info(data)
                state.initial[key] = value
            elif kind == TYPE_Q:
                state.add_default(data)
            elif kind == TYPE_B:
                _flag_bits(path, data, state)
            elif kind == 0 or size == 0 or size > CORRUPT_SIZE:
                raise Unhandled(f"a message of type {kind} and {size} bytes", at, True)
            # any other type is skipped, as pyulog does in the definitions
        except (IndexError, ValueError, KeyError, OverflowError, struct.error):
            raise Unhandled(f"a {chr(kind)!r} definition that does not parse", at, True) from None


def check_formats(path: Path, formats: Mapping[str, Any]) -> None:
    """Refuse formats that would make a parse unbounded: nested deeper than
    :data:`MAX_FORMAT_DEPTH`, recursive, larger than a message can be (counting each nested
    value as at least one byte, so that arrays of empty types cannot multiply without
    bound), or using a type that is not defined. ``formats``: name -> an object with
    ``fields`` (type, array size, name), pyulog's or :class:`MessageFormat`."""
    sizes: dict[str, int] = {}

    def size(name: str, depth: int) -> int:
        if name in sizes:
            return sizes[name]
        if depth > MAX_FORMAT_DEPTH:
            raise LogError(
                f"{path}: not a usable ULog file: message formats nested deeper than "
                f"{MAX_FORMAT_DEPTH} (or recursive) at {name!r}"
            )
        fmt = formats.get(name)
        if fmt is None:
            raise LogError(f"{path}: not a usable ULog file: format {name!r} is not defined")
        total = 0
        for type_name, array_size, _ in fmt.fields:
            n = max(int(array_size), 1)
            if type_name in TYPES:
                total += n * TYPES[type_name][1]
            else:
                total += n * max(size(type_name, depth + 1), 1)
            if total > MAX_MESSAGE_BYTES:
                raise LogError(
                    f"{path}: not a usable ULog file: format {name!r} would be larger than a "
                    f"ULog message can be ({MAX_MESSAGE_BYTES} bytes)"
                )
        sizes[name] = total
        return total

    for name in formats:
        size(name, 0)


# --- subscriptions ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Layout:
    """A format flattened as pyulog flattens it for a subscription."""

    field_data: list[FieldData]
    timestamp_idx: int
    dtype: np.dtype[Any]
    timestamp_offset: int  # bytes before the field named timestamp


def _layout(name: str, formats: dict[str, MessageFormat]) -> Layout:
    fields: list[FieldData] = []
    stamp_idx = -1

    def nested(prefix: str, type_name: str) -> None:
        nonlocal stamp_idx
        for type_fmt, array_size, field_name in formats[type_name].fields:
            if type_fmt in TYPES:
                if array_size > 0:
                    fields.extend(
                        FieldData(f"{prefix}{field_name}[{i}]", type_fmt) for i in range(array_size)
                    )
                else:
                    fields.append(FieldData(prefix + field_name, type_fmt))
                if prefix + field_name == "timestamp":
                    stamp_idx = len(fields) - 1
            elif array_size > 0:
                for i in range(array_size):
                    nested(f"{prefix}{field_name}[{i}].", type_fmt)
            else:
                nested(prefix + field_name + ".", type_fmt)

    nested("", name)
    while fields and fields[-1].field_name.startswith("_padding"):
        fields.pop()  # a padding at the end is not logged
    offset = 0
    for f in fields:
        if f.field_name == "timestamp":
            break
        offset += TYPES[f.type_str][1]
    dtype = np.dtype([(f.field_name, TYPES[f.type_str][2]) for f in fields])
    return Layout(fields, stamp_idx, dtype, offset)


def parse_subscription(
    data: bytes, formats: dict[str, MessageFormat], layouts: dict[str, Layout]
) -> Subscription:
    """An ADD_LOGGED_MSG body: its format flattened as pyulog flattens it (once per format,
    however many subscriptions share it)."""
    (multi_id,) = struct.unpack("<B", data[0:1])
    (msg_id,) = struct.unpack("<H", data[1:3])
    name = utf8(data[3:])
    if name not in layouts:
        layouts[name] = _layout(name, formats)
    lay = layouts[name]
    return Subscription(
        name, multi_id, msg_id, lay.field_data, lay.timestamp_idx, lay.dtype, lay.timestamp_offset
    )


def has_stamp(sub: Subscription) -> bool:
    return any(f.field_name == "timestamp" and f.type_str == "uint64_t" for f in sub.field_data)
