"""A fast path for numeric fields of ROS 2 (CDR) messages whose layout does not change.

Decoding every message in Python (mcap-ros2-support) costs ~30 us for an Imu message. When
all messages of a topic have the same length and byte order, a numeric field sits at the same
byte offset in each; the offset is found by matching the decoded value of the first message
against the raw bytes, the whole column is then read with numpy, and the result is checked
against the full decoder on a spread of messages. Anything ambiguous or inconsistent returns
None, and the caller decodes every message as before: the fast path never changes a value.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["fast_numeric_field", "cdr_rows"]

# (numpy code, size) per Python type of the decoded value; CDR aligns a primitive of size s to
# a multiple of s counted from the end of the 4-byte encapsulation header.
_FLOAT_TYPES = (("f8", 8), ("f4", 4))
_INT_TYPES = (
    ("i4", 4),
    ("u4", 4),
    ("i8", 8),
    ("u8", 8),
    ("i2", 2),
    ("u2", 2),
    ("i1", 1),
    ("u1", 1),
)
N_CHECK = 16


def _column(raw: NDArray[np.uint8], offset: int, size: int, dtype: str) -> NDArray[Any]:
    return raw[:, offset : offset + size].copy().view(dtype).ravel()


def cdr_rows(datas: list[bytes]) -> NDArray[np.uint8] | None:
    """The messages as the rows of one byte matrix, when the fast path can read them: enough
    messages, all of one length and one byte order. None otherwise."""
    count = len(datas)
    if count < 2 * N_CHECK:
        return None
    length = len(datas[0])
    if length < 8 or any(len(d) != length for d in datas):
        return None
    raw = np.frombuffer(b"".join(datas), dtype=np.uint8).reshape(count, length)
    if np.any(raw[:, 1] != raw[0, 1]) or raw[0, 1] not in (0, 1):
        return None
    return raw


def fast_numeric_field(
    datas: list[bytes],
    value_of: Callable[[int], Any],
    rows: NDArray[np.uint8] | None = None,
) -> NDArray[np.float64] | None:
    """Values of one numeric field in every message, or None to decode them all instead.

    ``value_of(i)`` fully decodes message i and returns the field (used on a few messages).
    ``rows``: :func:`cdr_rows` of ``datas``, when several fields of the same messages are
    read (made once, not once per field).
    """
    raw = cdr_rows(datas) if rows is None else rows
    if raw is None:
        return None
    count, length = raw.shape
    order = "<" if raw[0, 1] == 1 else ">"
    v0 = value_of(0)
    if isinstance(v0, bool) or not isinstance(v0, int | float):
        return None
    types = _FLOAT_TYPES if isinstance(v0, float) else _INT_TYPES
    found: list[tuple[int, int, str]] = []  # (offset, size, dtype) where message 0 holds v0
    for code, size in types:
        dt = order + code
        for off in range(4, length - size + 1, size):
            if np.frombuffer(raw[0, off : off + size].tobytes(), dtype=dt)[0] == v0:
                found.append((off, size, dt))
    if not found:
        return None
    check = sorted(set(np.linspace(0, count - 1, N_CHECK).astype(int).tolist()))
    values = [value_of(int(i)) for i in check]
    if any(isinstance(v, bool) or not isinstance(v, int | float) for v in values):
        return None  # not a numeric field in every message: the full decoder says where
    try:
        truth = np.array(values, dtype=float)
    except OverflowError:
        return None
    sample = raw[check]
    same = [
        _column(raw, off, size, dt)  # the whole column only where the sample agrees
        for off, size, dt in found
        if np.array_equal(_column(sample, off, size, dt).astype(float), truth, equal_nan=True)
    ]
    if not same or any(not np.array_equal(same[0], c, equal_nan=True) for c in same[1:]):
        return None  # no offset, or several that disagree: decode everything instead
    return np.asarray(same[0], dtype=float)
