"""A MAVLink telemetry log read: the messages auvid needs, the vehicle's HEARTBEATs (not the
ground station's), PARAM_VALUE, and who wrote it.

The packets are framed and decoded by :mod:`~auvid.logs.readers.tlog.packets` (numpy, the
layouts of pymavlink's ardupilotmega dialect) into columns, one :class:`Messages` a type
(record times, sources, a column a field); the signals are read from the columns, and the
few HEARTBEAT, PARAM_VALUE and STATUSTEXT rows are walked for the identity, parameters and
timeline. Each type keeps its first ``MAX_VALUES`` messages.

Times are the log's own record times (when the ground station received each packet), in
seconds from the earliest record of the types read; ATTITUDE, ATTITUDE_TARGET and
SERVO_OUTPUT_RAW are timed by the autopilot's clock since boot, put on the record clock
(:mod:`~auvid.logs.readers.tlog.clock`). Packets that fail their checksum
(damaged on the radio link, ``BAD_DATA``) are skipped and counted in a note, as are bytes
between records that belong to no packet; a log cut off mid-record is read to its last whole
record with a note of what was lost.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.config import LogConfig
from auvid.config.logconfig import ConfigTable
from auvid.errors import LogError
from auvid.logs.autopilot import (
    ArmingChange,
    AutopilotIdentity,
    LogParameters,
    ModeChange,
    ParameterChange,
    Timeline,
    check_changes,
)
from auvid.logs.listing import FieldInfo
from auvid.logs.rawlog import RawLog, RawSignal, SourceInfo
from auvid.logs.readers.base import ReadResult
from auvid.logs.readers.common import (
    pitch_wxyz,
    rate_hz,
    signal_from_arrays,
    truncation_note,
)
from auvid.logs.readers.tlog.clock import BOOT_CLOCK, BootTimes, boot_times, by_neighbours
from auvid.logs.readers.tlog.packets import Messages, Scan, scan_tlog
from auvid.logs.readers.zeroconfig import (
    SignalChoice,
    not_flown,
    read_mapped,
    resolve_config,
    zero_config,
)

__all__ = ["read_tlog", "WANTED"]

WANTED = (
    "ATTITUDE",
    "NAV_CONTROLLER_OUTPUT",
    "ATTITUDE_TARGET",
    "SERVO_OUTPUT_RAW",
    "HEARTBEAT",
    "PARAM_VALUE",
    "STATUSTEXT",
    "AUTOPILOT_VERSION",
)
MAV_AUTOPILOT_ARDUPILOT, MAV_AUTOPILOT_PX4 = 3, 12
MAV_MODE_FLAG_SAFETY_ARMED = 128
GCS_TYPES = {6, 18, 26, 27, 30}  # GCS, onboard controller, gimbal, ADSB, camera: not the vehicle
_FIRMWARE = re.compile(r"^(ArduSub|ArduCopter|ArduPlane|ArduRover)\s+(V\S+.*)$")
_ARDU_BY_TYPE = {12: "ArduSub", 1: "ArduPlane", 10: "ArduRover", 11: "ArduRover"}
MAX_VALUES = 5_000_000  # values kept per message field (a day of telemetry at 50 Hz)
FAR_S = 7 * 86400  # a record stamped this far from the log's median time is damaged
Array = NDArray[np.float64]


def _scan(path: Path) -> Scan:
    """The wanted messages by type, every type's count, where the last whole record ends,
    the packets that failed their checksum and the bytes in no record."""
    try:
        return scan_tlog(path, WANTED, MAX_VALUES)
    except MemoryError:
        raise LogError(
            f"{path}: not a usable telemetry log (it claims more memory than a log can)"
        ) from None
    except OSError as e:
        raise LogError(
            f"{path}: not a readable telemetry log ({type(e).__name__}: {e})"[:300]
        ) from None


def _seconds(msgs: Messages, t0_us: int) -> Array:
    """The record times of ``msgs`` in seconds from ``t0_us`` (at or before each)."""
    return (msgs.t_us - np.uint64(t0_us)).astype(np.float64) * 1e-6


def _ids(msgs: Messages) -> NDArray[np.int64]:
    """Each message's source as one number, system * 256 + component."""
    return msgs.system.astype(np.int64) * 256 + msgs.component


def _source(by_type: dict[str, Messages]) -> tuple[tuple[int, int] | None, list[str]]:
    """The source whose messages are read, and a note where there was a choice: the first
    vehicle to send a HEARTBEAT; without one, the source of the most ATTITUDEs."""
    hb = by_type["HEARTBEAT"]
    # a vehicle's HEARTBEAT: not a ground station's or a peripheral's
    ok = (
        np.zeros(0, np.int64)
        if not hb
        else np.flatnonzero(
            (hb.fields["autopilot"] != 8) & ~np.isin(hb.fields["type"], sorted(GCS_TYPES))
        )
    )
    if ok.size:
        ids = np.unique(_ids(hb)[ok])
        src = hb.source(int(ok[0]))
        if ids.size < 2:
            return src, []
        # the vehicle whose attitude the log holds; the first to beat among equals
        sent = _ids(by_type["ATTITUDE"])
        sent_by = {int(i): int(np.count_nonzero(sent == i)) for i in ids}
        most = max(sent_by, key=sent_by.__getitem__)
        if sent_by[most] > sent_by[src[0] * 256 + src[1]]:
            src = (most // 256, most % 256)
        return src, [
            f"HEARTBEATs from {ids.size} vehicles (MAVLink system, component: "
            f"{', '.join(f'({i // 256}, {i % 256})' for i in ids[:5].tolist())}): "
            f"({src[0]}, {src[1]}), the one that sent the most ATTITUDEs (the first to beat "
            "among equals), is read"
        ]
    att = by_type["ATTITUDE"]
    if not att:
        return None, []
    ids, n = np.unique(_ids(att), return_counts=True)
    if ids.size < 2:
        return None, []
    best = int(ids[np.argmax(n)])
    return (best // 256, best % 256), [
        f"ATTITUDE from {ids.size} sources and no vehicle's HEARTBEAT: the source that sent "
        f"the most, MAVLink system {best // 256}, component {best % 256}, is read"
    ]


def _identity(by_type: dict[str, Messages], hbs: Messages) -> AutopilotIdentity:
    from auvid.logs.readers.ulog.read import MAV_TYPES

    ap = int(hbs.fields["autopilot"][0]) if hbs else None
    mav = int(hbs.fields["type"][0]) if hbs else None
    firmware = None
    who = None
    for text in by_type["STATUSTEXT"].fields["text"]:
        m = _FIRMWARE.match(str(text).strip())
        if m:
            who, firmware = m.group(1), m.group(2)
            break
    sources = {"autopilot": "HEARTBEAT.autopilot", "vehicle_type": "HEARTBEAT.type"}
    if firmware:
        sources["firmware"] = "STATUSTEXT"
    if ap == MAV_AUTOPILOT_PX4:
        who = "PX4"
    elif ap == MAV_AUTOPILOT_ARDUPILOT:
        who = who or _ARDU_BY_TYPE.get(int(mav or 0), "ArduCopter")
    elif who is None:
        who = "unknown autopilot"
    vtype = MAV_TYPES.get(mav, f"MAV_TYPE {mav}") if mav is not None else None
    return AutopilotIdentity(who, firmware, vtype, mav, sources)


def _parameters(pv: Messages, t0_us: int) -> LogParameters:
    """The initial parameters and their changes from PARAM_VALUE, each float32 value as its
    shortest decimal (``float(str(np.float32(v)))``: 0.01, not 0.009999999776)."""
    initial: dict[str, float] = {}
    changes: list[ParameterChange] = []
    nonfinite: list[ParameterChange] = []
    raw = pv.fields["param_value"]
    finite = np.isfinite(raw)
    decimal = np.zeros(raw.size)
    if finite.any():  # each distinct value converted once
        bits = np.ascontiguousarray(raw[finite], dtype=np.float32).view(np.uint32)
        distinct, where = np.unique(bits, return_inverse=True)  # by bits: -0.0 is not 0.0
        as_text = [float(str(v)) for v in distinct.view(np.float32)]
        decimal[finite] = np.array(as_text)[where.reshape(-1)]
    t = _seconds(pv, t0_us).tolist()
    names = pv.fields["param_id"].tolist()
    last: dict[str, float] = {}  # each name's latest value
    for i, (name, ok) in enumerate(zip(names, finite.tolist(), strict=True)):
        if not name:
            continue
        if not ok:  # kept aside: a law that flies it is refused naming it
            nonfinite.append(ParameterChange(name, float(raw[i]), t[i]))
            continue
        v = float(decimal[i])
        if name not in initial:
            initial[name] = last[name] = v
        elif v != last[name]:  # a re-send of the same value (the ground station's list) is none
            changes.append(ParameterChange(name, v, t[i]))
            last[name] = v
    return LogParameters(initial, tuple(changes), "PARAM_VALUE", tuple(nonfinite))


def _changes(values: NDArray[np.int64]) -> list[int]:
    """The indices where ``values`` changes, the first included."""
    if not values.size:
        return []
    return np.flatnonzero(np.r_[True, values[1:] != values[:-1]]).tolist()


def _timeline(
    path: Path, hbs: Messages, identity: AutopilotIdentity, t0_us: int, end: float
) -> Timeline | None:
    from auvid.logs.flying import mode_table

    if not hbs:
        return None
    table = mode_table(identity) if identity.is_ardupilot else None
    t = _seconds(hbs, t0_us)
    armed = (hbs.fields["base_mode"].astype(np.int64) & MAV_MODE_FLAG_SAFETY_ARMED) != 0
    custom = hbs.fields["custom_mode"].astype(np.int64)
    arm_at, mode_at = _changes(armed), _changes(custom)
    check_changes(path, len(arm_at), len(mode_at), "HEARTBEATs")
    arming = [ArmingChange(float(t[i]), bool(armed[i])) for i in arm_at]
    modes = []
    for i in mode_at:
        n = int(custom[i])
        name = (table or {}).get(n, (f"custom_mode {n}", False))[0]
        modes.append(ModeChange(float(t[i]), name, n))
    return Timeline(
        tuple(arming), tuple(modes), 0.0, end, "HEARTBEAT.base_mode", "HEARTBEAT.custom_mode"
    )


def _found(
    by_type: dict[str, Messages], params: dict[str, float]
) -> tuple[dict[str, SignalChoice], dict[str, str]]:
    found: dict[str, SignalChoice] = {}
    missing: dict[str, str] = {}
    if by_type["ATTITUDE"]:
        found["theta"] = SignalChoice("ATTITUDE:pitch", "rad")
        found["q"] = SignalChoice("ATTITUDE:pitchspeed", "rad/s")
    else:
        missing["theta"] = missing["q"] = "the log has no ATTITUDE message"
    if by_type["NAV_CONTROLLER_OUTPUT"]:
        found["theta_r"] = SignalChoice(
            "NAV_CONTROLLER_OUTPUT:nav_pitch", "deg", None, math.pi / 180
        )
    elif by_type["ATTITUDE_TARGET"]:
        found["theta_r"] = SignalChoice("ATTITUDE_TARGET:q", "rad", "pitch_from_quaternion")
    else:
        missing["theta_r"] = "the log has no NAV_CONTROLLER_OUTPUT or ATTITUDE_TARGET"
    servo = next((n for n in range(1, 17) if params.get(f"SERVO{n}_FUNCTION") == 19), None)
    elevator = _elevator(servo, params) if servo is not None else None
    if isinstance(elevator, SignalChoice) and by_type["SERVO_OUTPUT_RAW"]:
        found["delta"] = elevator
    elif isinstance(elevator, str):
        missing["delta"] = elevator
    else:
        missing["delta"] = (
            "no SERVO_OUTPUT_RAW servo has SERVOn_FUNCTION 19 (elevator) in the log's "
            "PARAM_VALUE: the pitch command is mixed into the motors; map [signals] delta"
        )
    return found, missing


def _near(t: NDArray[np.uint64], mid: np.uint64) -> NDArray[np.bool_]:
    """Which stamps lie within :data:`FAR_S` of ``mid`` (us)."""
    return np.where(t >= mid, t - mid, mid - t) <= np.uint64(FAR_S * 1_000_000)


def _plausibly_stamped(by_type: dict[str, Messages]) -> tuple[dict[str, Messages], int]:
    """The messages whose record times lie within :data:`FAR_S` of the median record time
    (a stamp of 0 or of 2^64 - 1 us would stretch the log's time to millennia), and how many
    were not."""
    stamps = [m.t_us for m in by_type.values() if m]
    if not stamps:
        return by_type, 0
    mid = np.uint64(np.median(np.concatenate(stamps)))
    start = min(int(x[_near(x, mid)].min()) for x in stamps if _near(x, mid).any())
    far = 0
    out = {}
    for kind, m in by_type.items():
        t = m.t_us
        near = _near(t, mid)
        far += int(t.size - np.count_nonzero(near))
        if near.all():
            out[kind] = m
        elif kind == "PARAM_VALUE":
            # a parameter is kept whatever its stamp (dropping it would fly its default):
            # it takes the stamp of the parameter sent before it (none: the log's start)
            prev = np.maximum.accumulate(np.where(near, np.arange(t.size), -1))
            fixed = np.where(prev >= 0, t[np.maximum(prev, 0)], np.uint64(start))
            out[kind] = replace(m, t_us=fixed.astype(np.uint64))
        else:
            out[kind] = m.take(near)
    return out, far


def _timed(by_type: dict[str, Messages], t0_us: int) -> tuple[int, dict[str, BootTimes]]:
    """The records' origin and the messages timed by the autopilot's clock
    (:mod:`~auvid.logs.readers.tlog.clock`): the origin moved back to the earliest of them,
    so that no time is negative."""
    kinds = {k: m for k in BOOT_CLOCK if (m := by_type.get(k))}
    timed = boot_times(kinds, {k: _seconds(m, t0_us) for k, m in kinds.items()})
    first = min((float(bt.t[0]) for bt in timed.values() if bt.t.size), default=0.0)
    lead_us = min(math.ceil(max(0.0, -first) * 1e6), t0_us)
    lead = lead_us * 1e-6
    return t0_us - lead_us, {k: replace(bt, t=bt.t + lead) for k, bt in timed.items()}


def _neighbours(
    by_type: dict[str, Messages], timed: dict[str, BootTimes], t0_us: int
) -> tuple[Array, Array, NDArray[np.int64]]:
    """ATTITUDE's record times, send times (the autopilot's clock) and file offsets, in time
    order: the timed packets that put the others on the clock; none where it has no clock."""
    ref = timed.get("ATTITUDE")
    att = by_type["ATTITUDE"]
    if ref is None or ref.unused is not None or att.at.size != len(att):
        return np.zeros(0), np.zeros(0), np.zeros(0, np.int64)
    return _seconds(att, t0_us)[ref.order], ref.t, att.at[ref.order]


def _clock_notes(timed: dict[str, BootTimes]) -> list[str]:
    notes = []
    for kind, bt in timed.items():
        if bt.unused:
            notes.append(bt.unused)
        elif bt.repeated:
            notes.append(
                f"{bt.repeated} {kind} messages were received twice (the same time since "
                "boot) and are kept once"
            )
    boots = max((bt.boots for bt in timed.values()), default=1)
    if boots > 1:
        notes.append(
            f"the autopilot's time since boot starts again {boots - 1} times (it rebooted): "
            "each boot is put on the record clock by its own least delays"
        )
    return notes


def _elevator(n: int, params: dict[str, float]) -> SignalChoice | str:
    """The elevator's servo ``n`` as the autopilot's command: its PWM (us) about
    SERVOn_TRIM over half of SERVOn_MAX - SERVOn_MIN (ArduPilot's defaults 1500, 1900, 1100),
    negated when SERVOn_REVERSED; the mapping is linear, exact where the trim is centred.
    Where they are no servo's range, why (delta is then missing for it)."""
    lo, hi = params.get(f"SERVO{n}_MIN", 1100.0), params.get(f"SERVO{n}_MAX", 1900.0)
    trim = params.get(f"SERVO{n}_TRIM", 1500.0)
    if not (500.0 <= lo < trim < hi <= 2500.0 and hi - lo >= 100.0):
        return (
            f"SERVO{n}_MIN, SERVO{n}_TRIM, SERVO{n}_MAX = {lo:g}, {trim:g}, {hi:g} in the log's "
            "PARAM_VALUE are not a servo's range (MIN < TRIM < MAX, within 500 to 2500 us, "
            f"at least 100 us wide): map [signals] delta as the command yourself, e.g. "
            f'{{ source = "SERVO_OUTPUT_RAW:servo{n}_raw", scale = 0.0025, offset = -3.75 }}'
        )
    scale = (-1.0 if params.get(f"SERVO{n}_REVERSED", 0.0) else 1.0) * 2.0 / (hi - lo)
    return SignalChoice(f"SERVO_OUTPUT_RAW:servo{n}_raw", "command", None, scale, -scale * trim)


def _notes(path: Path, scan: Scan) -> list[str]:
    notes: list[str] = []
    if scan.bad:
        notes.append(
            f"{scan.bad} packets failed their checksum (damaged on the link) and were skipped"
        )
    if scan.skipped:
        notes.append(
            f"{scan.skipped} bytes between records belong to no MAVLink packet (damaged on "
            "the link or in the file) and were skipped"
        )
    size = path.stat().st_size
    if scan.end < size:
        notes.append(truncation_note("telemetry", scan.end, size))
    return notes


def _sources(
    by_type: dict[str, Messages], counts: dict[str, int], t0_us: int, partial: bool
) -> tuple[SourceInfo, ...]:
    """Each type's count and rate (the vehicle's messages for the four signal types), and
    with ``partial`` the first message's numbers."""
    sources = []
    for kind, n in sorted(counts.items()):
        msgs = by_type.get(kind)
        rate = rate_hz(_seconds(msgs, t0_us)) if msgs else None
        fields = None
        if partial and msgs:
            fields = tuple(
                FieldInfo(f"{kind}:{k}", type(v).__name__, v)
                for k, v in msgs.row(0).items()
                if isinstance(v, int | float) and not isinstance(v, bool)
            )
        sources.append(SourceInfo(kind, "MAVLink message", n, rate, fields))
    return tuple(sources)


def read_tlog(
    path: Path, config: LogConfig | ConfigTable | None, salvage: bool, partial: bool
) -> ReadResult:
    """Read a telemetry log (module docstring); ``config`` None: the log's own config."""
    scan = _scan(path)
    by_type, counts = dict(scan.messages), scan.counts
    if sum(counts.values()) - scan.bad == 0:
        raise LogError(f"{path}: not a readable telemetry log (no MAVLink packet in it)")
    notes = _notes(path, scan)
    by_type, far = _plausibly_stamped(by_type)
    if far:
        notes.append(
            f"{far} records stamped more than {FAR_S // 86400} days from the log's median time "
            "(damaged stamps) were skipped (a parameter among them is kept, at the time of the "
            "one before it)"
        )
    kept = [m for m in by_type.values() if m]
    hb = by_type["HEARTBEAT"]
    src, who = _source(by_type)
    notes += who
    hbs = hb.from_source(src) if src is not None and hb else hb.take(np.zeros(0, np.int64))
    for k in WANTED:  # the vehicle's: its signals, parameters and words
        if src is not None and k != "HEARTBEAT":
            by_type[k] = by_type[k].from_source(src)
    t0_us, timed = _timed(by_type, min(int(m.t_us.min()) for m in kept) if kept else 0)
    notes += _clock_notes(timed)
    end = max(float(_seconds(m, t0_us).max()) for m in kept) if kept else 0.0
    identity = _identity(by_type, hbs)
    params = _parameters(by_type["PARAM_VALUE"], t0_us)
    timeline = _timeline(path, hbs, identity, t0_us, end)
    found, missing = _found(by_type, params.initial)
    zero = zero_config(path.name, identity, params, found, timeline, missing)
    cfg, used, choices = resolve_config(path, zero, config, partial)
    signals: dict[str, RawSignal] = {}
    missing_out: dict[str, str] = {}
    if cfg is None:
        missing_out = {
            s: missing.get(s, zero.problem or "no config")
            for s in ("theta", "q", "delta", "theta_r")
        }
    else:
        signals, missing_out = read_mapped(
            path,
            cfg,
            missing,
            partial,
            lambda s, spec: _signal(path, by_type, s, spec, (t0_us, timed, notes), found, missing),
            lambda: not_flown(path, cfg, identity, params, timeline),
        )
    raw = RawLog(
        str(path),
        "tlog",
        signals,
        _sources(by_type, counts, t0_us, partial),
        tuple(notes),
        zero.table,  # the config the log gives itself, before a user's is merged
        missing_out,
        stamps_in_seconds=True,
        about=identity.about(),
        parameters=params,
        autopilot=identity,
        timeline=timeline,
        config_choices=choices,
    )
    return ReadResult(raw, cfg, used)


def _signal(
    path: Path,
    by_type: dict[str, Messages],
    s: str,
    spec: Any,
    clock: tuple[int, dict[str, BootTimes], list[str]],
    found: dict[str, SignalChoice],
    missing: dict[str, str],
) -> RawSignal:
    t0_us, timed, notes = clock
    where = f"{path}: [signals] {s} = {spec.source!r}"
    kind, field = spec.topic, spec.field_path
    msgs = by_type.get(kind)
    if not msgs:
        if kind not in by_type:
            raise LogError(
                f"{where}: auvid reads {', '.join(WANTED[:4])} from telemetry; {kind} is not one"
            )
        raise LogError(f"{path}: {missing.get(s, f'the log has no {kind} message')}")
    column = msgs.fields.get(field)
    if column is None:
        names = ", ".join(msgs.fieldnames)
        raise LogError(f"{where}: {kind} has no field {field!r}; it has: {names}")
    t = _seconds(msgs, t0_us)
    if kind in timed and timed[kind].unused is None:  # on the autopilot's clock, in order
        t, column = timed[kind].t, column[timed[kind].order]
    else:  # by the delays of the timed packets received beside them
        t, order, repeated = by_neighbours(t, msgs.at, _neighbours(by_type, timed, t0_us))
        column = column[order]
        note = f"{repeated} {kind} messages repeat an earlier time and are dropped"
        if repeated and note not in notes:
            notes.append(note)
    if spec.transform == "pitch_from_quaternion":
        if column.ndim != 2 or column.shape[1] != 4 or column.dtype.kind != "f":
            raise LogError(f"{where}: {kind}:{field} is not a quaternion (4 numbers)")
        qs = column.astype(np.float64)
        v = pitch_wxyz(qs[:, 0], qs[:, 1], qs[:, 2], qs[:, 3])  # MAVLink's q is w, x, y, z
    else:
        if column.ndim != 1 or column.dtype.kind not in "iuf":
            what = "text" if column.dtype.kind == "O" else f"an array of {column.shape[1]}"
            raise LogError(f"{where}: {kind}:{field} is {what}, not a number")
        v = column.astype(np.float64)
    unit = found[s].unit if s in found and found[s].source == spec.source else ""
    if kind == "SERVO_OUTPUT_RAW" and not unit and (spec.scale, spec.offset) == (1.0, 0.0):
        unit = "PWM us"  # as the servo was driven: not yet a command
    return signal_from_arrays(s, spec, t, v, unit)
