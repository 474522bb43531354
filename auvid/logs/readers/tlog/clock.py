"""Telemetry's signals timed by the autopilot's own clock.

A telemetry record's time is when the ground station received the packet: the link batches
packets, so messages the autopilot sent 100 ms apart are stamped alike, and delays them by
tens of milliseconds that vary. ATTITUDE and ATTITUDE_TARGET carry the autopilot's time
since boot (``time_boot_ms``), SERVO_OUTPUT_RAW its microseconds since boot (``time_usec``,
32 bits: they wrap every 71.6 minutes). Those messages are timed by that clock, moved onto
the record clock by the least delays seen in each boot of the autopilot (their
:data:`LOW_Q` quantile: one stamp damaged early moves nothing): the times between theta, q
and the fin are the autopilot's, and the HEARTBEATs' arming and modes stay on the record
clock they share.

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

# each type's time since boot: its field, the field's unit in seconds, where it wraps (32
# bits: microseconds after 71.6 minutes, milliseconds after 49.7 days)
BOOT_CLOCK: dict[str, tuple[str, float, int]] = {
    "ATTITUDE": ("time_boot_ms", 1e-3, 2**32),
    "ATTITUDE_TARGET": ("time_boot_ms", 1e-3, 2**32),
    "SERVO_OUTPUT_RAW": ("time_usec", 1e-6, 2**32),
}
REBOOT_S = 0.2  # a step back in boot time larger than this is a reboot (else a reordering)
OFF_SHARE, OFF_S = 0.1, 1.0  # a boot clock this far off the records' span is not used
SHARED_S = 1.0  # types whose boots sit this close on the record clock share one offset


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


def _unwrapped(ticks: NDArray[np.int64], wrap: int, unit: float) -> NDArray[np.int64]:
    """``ticks`` with each wrap of the counter undone: a step back by all but two minutes
    of ``wrap`` (a reboot steps back from anywhere)."""
    if ticks.size < 2:
        return ticks
    back = np.diff(ticks) < -(wrap - int(120 / unit))
    return ticks + wrap * np.concatenate([[0], np.cumsum(back)])


@dataclass(frozen=True)
class _Boots:
    """A type's times since boot (s), which boot each message is in, and each boot's offset
    onto the record clock (s: its least delays, :func:`_low_quantile`)."""

    boot: Array
    boot_no: NDArray[np.int64]
    offsets: Array

    def timed(self, offsets: Array) -> BootTimes:
        t = self.boot + offsets[self.boot_no]
        order = np.argsort(t, kind="stable")
        t = t[order]
        fresh = np.concatenate([[True], np.diff(t) > 0])
        return BootTimes(t[fresh], order[fresh], int(np.count_nonzero(~fresh)), offsets.size)


LOW_Q = 0.02  # each boot's offset: this quantile of its delays (one damaged early stamp is none)


def _low_quantile(delay: Array, boot_no: NDArray[np.int64], n: int) -> Array:
    """Each of the ``n`` boots' :data:`LOW_Q` quantile of ``delay`` (its least delays, but
    for a stamp damaged early that the least alone would take)."""
    order = np.lexsort((delay, boot_no))
    counts = np.bincount(boot_no, minlength=n)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    pick = starts + np.floor(LOW_Q * np.maximum(counts - 1, 0)).astype(np.int64)
    out = np.full(n, np.inf)
    has = counts > 0
    out[has] = delay[order][pick[has]]
    return out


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

    offsets = _low_quantile(record_s - boot, boot_no, n)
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
    the record clock by the least of the types' offsets, where the types' boots count
    alike and sit within :data:`SHARED_S` of each other on the record clock (else each type
    by its own: a microsecond count that wrapped before the log began is offset by 4295 s
    from the millisecond one)."""
    found = {k: _boots(m, record_s[k]) for k, m in types.items()}
    clocks = {k: b for k, b in found.items() if isinstance(b, _Boots)}
    common = None
    if len({b.offsets.size for b in clocks.values()}) == 1:
        offsets = np.array([b.offsets for b in clocks.values()])
        if np.all(np.ptp(offsets, axis=0) <= SHARED_S):
            common = offsets.min(axis=0)
    out: dict[str, BootTimes] = {}
    for k, b in found.items():
        if isinstance(b, str):
            out[k] = BootTimes(record_s[k], np.arange(record_s[k].size), unused=b)
        elif b is not None:
            out[k] = b.timed(common if common is not None else b.offsets)
    return out


def by_neighbours(
    record_s: Array, at: NDArray[np.int64], near: tuple[Array, Array, NDArray[np.int64]]
) -> tuple[Array, NDArray[np.int64], int]:
    """Messages without a clock of their own (NAV_CONTROLLER_OUTPUT), received at
    ``record_s`` from file offsets ``at``, put on the autopilot's clock by the timed
    packets around them (``near``: their record times, send times and file offsets): the
    link keeps the order, so each was sent between the timed packets before and after it in
    the file; the ones between the same two are spread evenly between them (one: midway).
    The error is at most one period of the timed packets (however the link stalled), where
    the record time is late by the whole stall. Before the first timed packet or after the
    last: the record time less the timed packets' median delay. Returns the times
    (increasing), which messages they are, and how many repeat an earlier time (dropped).
    Without timed packets, the record times."""
    near_rec, near_t, near_at = near
    if near_t.size:
        by_at = np.argsort(near_at, kind="stable")
        sent, where = near_t[by_at], near_at[by_at]
        n = sent.size
        by_file = np.argsort(at, kind="stable")
        i = np.searchsorted(where, at[by_file])  # the timed packets before each
        guess = record_s[by_file] - float(np.median(near_rec - near_t))
        first = np.concatenate([[True], i[1:] != i[:-1]])
        start = np.maximum.accumulate(np.where(first, np.arange(i.size), 0))
        j = np.arange(i.size) - start  # its place among those between the same two
        m = np.bincount(i, minlength=n + 1)[i]
        inside = (i > 0) & (i < n)
        lo, hi = sent[np.maximum(i - 1, 0)], sent[np.minimum(i, n - 1)]
        spread = lo + (j + 1) / (m + 1) * (hi - lo)
        t = np.where(inside, spread, np.where(i == 0, np.minimum(guess, hi), np.maximum(guess, lo)))
        record_s = np.empty_like(record_s)
        record_s[by_file] = t
    order = np.argsort(record_s, kind="stable")
    t = record_s[order]
    fresh = np.concatenate([[True], np.diff(t) > 0])
    return t[fresh], order[fresh], int(np.count_nonzero(~fresh))
