"""Telemetry's signals timed by the autopilot's own clock.

A telemetry record's time is when the ground station received the packet: the link batches
packets, so messages the autopilot sent 100 ms apart are stamped alike, and delays them by
tens of milliseconds that vary. ATTITUDE and ATTITUDE_TARGET carry the autopilot's time
since boot (``time_boot_ms``), SERVO_OUTPUT_RAW its microseconds since boot (``time_usec``,
32 bits: they wrap every 71.6 minutes). Those messages are timed by that clock, moved onto
the record clock by the smallest delay seen in each boot of the autopilot (the
least-delayed packet's): the times between theta, q and the fin are the autopilot's, and
the HEARTBEATs' arming and modes stay on the record clock they share.

A boot clock that does not keep time with the records (its span within a boot more than a
tenth, and a second, off the records' span: a message that does not fill it in) is not
used; the messages keep their record times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from auvid.logs.readers.tlog.packets import Messages

__all__ = ["BOOT_CLOCK", "BootTimes", "boot_times"]

Array = NDArray[np.float64]

# each type's time since boot: its field, the field's unit in seconds, where it wraps (None:
# a 32-bit millisecond count wraps after 49 days, longer than any log)
BOOT_CLOCK: dict[str, tuple[str, float, int | None]] = {
    "ATTITUDE": ("time_boot_ms", 1e-3, None),
    "ATTITUDE_TARGET": ("time_boot_ms", 1e-3, None),
    "SERVO_OUTPUT_RAW": ("time_usec", 1e-6, 2**32),
}
REBOOT_S = 1.0  # a step back in boot time larger than this is a reboot (else a reordering)
OFF_SHARE, OFF_S = 0.1, 1.0  # a boot clock this far off the records' span is not used


@dataclass(frozen=True)
class BootTimes:
    """A type's messages on the autopilot's clock: their times (s on the record clock, from
    the records' origin; increasing), which messages they are (indices, in time order), how
    many were received twice (the same boot time: dropped) and how many boots; or, with
    ``unused`` saying why, the record times as they are."""

    t: Array
    order: NDArray[np.int64]
    repeated: int = 0
    boots: int = 1
    unused: str | None = None


def _unwrapped(ticks: NDArray[np.int64], wrap: int | None, unit: float) -> NDArray[np.int64]:
    """``ticks`` with each wrap of the counter undone: a step back from within a minute of
    ``wrap`` to within a minute of 0 (a reboot steps back from anywhere)."""
    if wrap is None or ticks.size < 2:
        return ticks
    back = np.diff(ticks) < -(wrap - int(120 / unit))
    return ticks + wrap * np.concatenate([[0], np.cumsum(back)])


@dataclass(frozen=True)
class _Boots:
    """A type's times since boot (s), which boot each message is in, and each boot's least
    record delay (s)."""

    boot: Array
    boot_no: NDArray[np.int64]
    offsets: Array

    def timed(self, offsets: Array) -> BootTimes:
        t = self.boot + offsets[self.boot_no]
        order = np.argsort(t, kind="stable")
        t = t[order]
        fresh = np.concatenate([[True], np.diff(t) > 0])
        return BootTimes(t[fresh], order[fresh], int(np.count_nonzero(~fresh)), offsets.size)


def _boots(msgs: Messages, record_s: Array) -> _Boots | str | None:
    """``msgs``' clock since boot; why it is not used (it does not keep time); None for a
    type without one."""
    spec = BOOT_CLOCK.get(msgs.name)
    if spec is None or spec[0] not in msgs.fields or len(msgs) < 2:
        return None
    name, unit, wrap = spec
    boot = _unwrapped(msgs.fields[name].astype(np.int64), wrap, unit).astype(np.float64) * unit
    boot_no = np.concatenate([[0], np.cumsum(np.diff(boot) < -REBOOT_S)])
    n = int(boot_no[-1]) + 1

    def per_boot(x: Array, at: np.ufunc, start: float) -> Array:
        out = np.full(n, start)
        at.at(out, boot_no, x)
        return out

    offsets = per_boot(record_s - boot, np.minimum, np.inf)
    span_boot = per_boot(boot, np.maximum, -np.inf) - per_boot(boot, np.minimum, np.inf)
    span_rec = per_boot(record_s, np.maximum, -np.inf) - per_boot(record_s, np.minimum, np.inf)
    off = np.abs(span_boot - span_rec) > np.maximum(OFF_S, OFF_SHARE * span_rec)
    if off.any():  # the first boot whose clock does not keep time with its records
        b = int(np.flatnonzero(off)[0])
        return (
            f"{msgs.name}.{name} spans {span_boot[b]:.3g} s where its records span "
            f"{span_rec[b]:.3g} s: it does not keep time, so the record times are used"
        )
    return _Boots(boot, boot_no, offsets)


def boot_times(types: dict[str, Messages], record_s: dict[str, Array]) -> dict[str, BootTimes]:
    """Each of ``types`` that has a clock since boot timed by it (module docstring), given
    the messages' record times ``record_s``. The types share one clock: each boot is put on
    the record clock by the least-delayed packet of them all (the types' boots counted
    alike; else each type by its own)."""
    found = {k: _boots(m, record_s[k]) for k, m in types.items()}
    clocks = {k: b for k, b in found.items() if isinstance(b, _Boots)}
    sizes = {b.offsets.size for b in clocks.values()}
    common = np.min([b.offsets for b in clocks.values()], axis=0) if len(sizes) == 1 else None
    out: dict[str, BootTimes] = {}
    for k, b in found.items():
        if isinstance(b, str):
            out[k] = BootTimes(record_s[k], np.arange(record_s[k].size), unused=b)
        elif b is not None:
            out[k] = b.timed(common if common is not None else b.offsets)
    return out
