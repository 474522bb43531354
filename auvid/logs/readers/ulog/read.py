"""A ULog read: the messages the config needs, the parameters, who wrote it, the arming and
mode timeline, and the signals.

The file is read by auvid's own reader of the ULog specification (:mod:`.scan`: one walk
over the message headers, numpy for the data, only the fields asked for decoded), whose
values, stamps and parameters are pyulog's exactly. What that reader leaves to pyulog
(:class:`~.scan.Unhandled`: damage, appended data, the structures pyulog reads in its own
way) is parsed by pyulog in a child process bounded in memory and time
(:func:`~auvid.logs.readers.common.run_bounded`), with pyulog's message filter.

The log's formats are checked before its data is parsed (a format nested too deeply, or
one whose messages would exceed a ULog message's 65535 bytes, is refused), so a hostile
file is refused in bounded memory. A log cut off mid-write is read to its last whole
message with a note saying how much was lost; a corrupt log (pyulog flags it so) is
refused unless ``salvage``.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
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
from auvid.logs.listing import MAX_FIELDS, FieldInfo
from auvid.logs.rawlog import RawLog, RawSignal, SourceInfo
from auvid.logs.readers.base import ReadResult
from auvid.logs.readers.common import (
    corrupt_refusal,
    pitch_wxyz,
    quiet,
    rate_hz,
    run_bounded,
    signal_from_arrays,
    truncation_note,
)
from auvid.logs.readers.zeroconfig import (
    SignalChoice,
    not_flown,
    read_mapped,
    resolve_config,
    zero_config,
)

__all__ = ["read_ulog", "parse_pyulog", "DEFAULT_SIGNALS", "MAV_TYPES", "px4_version"]

Array = NDArray[np.float64]
QUAT = "pitch_from_quaternion"

#: each signal's places in a PX4 log, newest first: (message, field, transform, unit)
DEFAULT_SIGNALS: dict[str, tuple[tuple[str, str, str | None, str], ...]] = {
    "theta": (("vehicle_attitude", "q", QUAT, "rad"),),
    "q": (
        ("vehicle_angular_velocity", "xyz[1]", None, "rad/s"),
        ("vehicle_attitude", "pitchspeed", None, "rad/s"),
    ),
    "theta_r": (
        ("vehicle_attitude_setpoint", "q_d", QUAT, "rad"),
        ("vehicle_attitude_setpoint", "pitch_body", None, "rad"),
    ),
    "delta": (
        ("vehicle_torque_setpoint", "xyz[1]", None, "normalised"),
        ("actuator_controls_0", "control[1]", None, "normalised"),
    ),
}
TIMELINE_MESSAGES = ("vehicle_status", "vehicle_control_mode")
MAV_TYPES = {
    0: "generic",
    1: "fixed wing",
    2: "quadrotor",
    3: "coaxial helicopter",
    4: "helicopter",
    10: "ground rover",
    11: "surface boat",
    12: "submarine",
    13: "hexarotor",
    14: "octorotor",
    15: "tricopter",
    19: "VTOL tiltrotor",
    20: "VTOL",
    21: "VTOL tailsitter",
    22: "VTOL",
    29: "dodecarotor",
}
ARMED = 2  # vehicle_status.arming_state ARMED, in the old numbering and the new


class _Tracked(io.RawIOBase):
    """The file as pyulog reads it, remembering where the last read that came up short
    began: a log cut off mid-message ends there."""

    def __init__(self, path: Path) -> None:
        self._f = path.open("rb")
        self.short_at: int | None = None
        self._prev = 0

    def read(self, n: int = -1) -> bytes:
        at = self._f.tell()
        data = self._f.read(n)
        if n is not None and n >= 0 and len(data) < n and self.short_at is None:
            # a short body means its header (the read before) began the lost message
            self.short_at = self._prev if n != 3 and n > len(data) else at
        self._prev = at
        return data

    def seek(self, offset: int, whence: int = 0) -> int:
        return self._f.seek(offset, whence)

    def tell(self) -> int:
        return self._f.tell()

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def close(self) -> None:
        self._f.close()
        super().close()


def px4_version(release: Any) -> str | None:
    """ver_sw_release (0xAABBCCTT: major, minor, patch, type) as ``v1.15.0`` plus the type
    when not a release (``dev``, ``alpha``, ``beta``, ``rc``)."""
    if not isinstance(release, int) or release <= 0:
        return None
    major, minor, patch, kind = (
        (release >> 24) & 0xFF,
        (release >> 16) & 0xFF,
        (release >> 8) & 0xFF,
        release & 0xFF,
    )
    tag = {0: " dev", 64: " alpha", 128: " beta", 192: " rc", 255: ""}.get(kind, "")
    return f"v{major}.{minor}.{patch}{tag}"


@dataclass
class _Parsed:
    ulog: Any  # a ULogScan, or pyulog's ULog: the same attributes
    kept_bytes: int | None  # where the cut-off message began (None: ends whole)
    size: int


def _parse(path: Path, topics: list[str] | None, salvage: bool) -> _Parsed:
    """``path`` parsed (only ``topics``, or all), by auvid's reader or, for what it leaves
    to pyulog, by pyulog in a bounded child process; every failure a LogError naming the
    file."""
    from auvid.logs.readers.ulog.scan import Unhandled, scan_ulog

    try:
        scan = scan_ulog(path, topics)
    except Unhandled as u:
        if u.corrupt and not salvage:  # pyulog would find it corrupt: refused as it is
            raise corrupt_refusal(path, "ULog", str(u)) from None
        return run_bounded(parse_pyulog, path, topics, path=path, kind="ULog file")
    except OSError as e:
        raise LogError(f"{path}: cannot be read ({e.strerror})") from None
    except MemoryError:
        raise LogError(
            f"{path}: not a usable ULog file (it claims more memory than a log can)"
        ) from None
    return _Parsed(scan, scan.kept_bytes, scan.size)


def parse_pyulog(path: Path, topics: list[str] | None) -> _Parsed:
    """pyulog's parse of ``path`` (only ``topics``, or all), its formats checked first,
    quiet; every failure a LogError naming the file. The reference and the fallback: called
    in-process by the tests and the benchmark, in a bounded child by :func:`_parse`."""
    from pyulog import ULog

    from auvid.logs.readers.ulog.scan import check_formats

    size = path.stat().st_size
    try:
        with quiet():
            head = ULog(str(path), parse_header_only=True)
        check_formats(path, head.message_formats)
        tracked = _Tracked(path)
        with quiet():
            ulog = ULog(tracked, topics)  # closes the file
    except LogError:
        raise
    except MemoryError:
        raise LogError(
            f"{path}: not a usable ULog file (it claims more memory than a log can)"
        ) from None
    except Exception as e:  # pyulog's own failures: a header or definitions it cannot parse
        raise LogError(
            f"{path}: not a readable ULog file ({type(e).__name__}: {e})"[:300]
        ) from None
    return _Parsed(ulog, tracked.short_at, size)


def _first(d: Any, field: str) -> Any:
    """A field's first value, decoding no more of it than that where the reader allows."""
    first = getattr(d.data, "first", None)
    return first(field) if first is not None else d.data[field][0]


def _datasets(ulog: Any) -> dict[str, Any]:
    """Each message by name (instance 0; other instances as ``name.N``)."""
    out = {}
    for d in ulog.data_list:
        out[d.name if d.multi_id == 0 else f"{d.name}.{d.multi_id}"] = d
    return out


def _seconds(ulog: Any, stamps_us: Any) -> Array:
    return (np.asarray(stamps_us, dtype=np.float64) - float(ulog.start_timestamp)) * 1e-6


def _identity(ulog: Any) -> AutopilotIdentity:
    info = ulog.msg_info_dict
    params = ulog.initial_parameters
    sources = {"autopilot": "sys_name" if "sys_name" in info else "ULog magic"}
    name = str(info.get("sys_name") or "PX4")
    firmware = px4_version(info.get("ver_sw_release"))
    sw = info.get("ver_sw")
    if isinstance(sw, str) and sw:
        firmware = f"{firmware} ({sw[:8]})" if firmware else sw[:8]
    if firmware:
        sources["firmware"] = "ver_sw_release, ver_sw"
    mav = params.get("MAV_TYPE")
    mav_type = int(mav) if isinstance(mav, int | float) and math.isfinite(mav) else None
    vtype = MAV_TYPES.get(mav_type, f"MAV_TYPE {mav_type}") if mav_type is not None else None
    if mav_type is not None:
        sources["vehicle_type"] = "MAV_TYPE"
    hw = info.get("ver_hw")
    if isinstance(hw, str) and hw and vtype:
        vtype = f"{vtype} on {hw}"
    return AutopilotIdentity(
        "PX4" if "px4" in name.lower() else name, firmware, vtype, mav_type, sources
    )


def _value(v: Any) -> float:
    """A parameter as the autopilot holds it: a float32 as its shortest decimal (0.15, not
    0.15000000596), an int32 as it is."""
    return float(str(np.float32(v))) if isinstance(v, float) else float(v)


def _parameters(ulog: Any) -> LogParameters:
    initial = {
        str(k): _value(v)
        for k, v in ulog.initial_parameters.items()
        if isinstance(v, int | float) and math.isfinite(v)
    }
    # kept aside: a law that flies one is refused naming it (a start value at 0 s)
    nonfinite = [
        ParameterChange(str(k), float(v), 0.0)
        for k, v in ulog.initial_parameters.items()
        if isinstance(v, float) and not math.isfinite(v)
    ]
    changes = []
    for ts, name, value in ulog.changed_parameters:
        if isinstance(value, int | float):
            t = (float(ts) - float(ulog.start_timestamp)) * 1e-6
            if math.isfinite(value):
                changes.append(ParameterChange(str(name), _value(value), t))
            else:
                nonfinite.append(ParameterChange(str(name), float(value), t))
    changes.sort(key=lambda c: c.t_s)
    nonfinite.sort(key=lambda c: c.t_s)
    return LogParameters(initial, tuple(changes), "ULog parameters", tuple(nonfinite))


def _timeline(path: Path, ulog: Any, sets: dict[str, Any]) -> Timeline | None:
    from auvid.logs.flying import px4_mode_name

    start = 0.0
    end = (float(ulog.last_timestamp) - float(ulog.start_timestamp)) * 1e-6
    vs = sets.get("vehicle_status")
    if vs is None or any(k not in vs.data for k in ("timestamp", "arming_state", "nav_state")):
        return None
    t = _seconds(ulog, vs.data["timestamp"])
    arm = np.asarray(vs.data["arming_state"]) == ARMED
    nav = np.asarray(vs.data["nav_state"]).astype(int)
    arm_at = np.flatnonzero(arm[1:] != arm[:-1]) + 1
    edges = np.flatnonzero(nav[1:] != nav[:-1]) + 1
    check_changes(path, arm_at.size, edges.size, "vehicle_status")
    arming = [ArmingChange(float(t[0]), bool(arm[0]))] if t.size else []
    for i in arm_at:
        arming.append(ArmingChange(float(t[i]), bool(arm[i])))
    att = _attitude_flag(ulog, sets.get("vehicle_control_mode"))
    modes = []
    change: list[int] = [0, *(int(i) for i in edges)] if t.size else []
    for j in change:
        n = int(nav[j])
        flag = att(float(t[j])) if n == 14 else None  # OFFBOARD: as the log says
        modes.append(ModeChange(float(t[j]), px4_mode_name(n), n, flag))
    return Timeline(
        tuple(arming),
        tuple(modes),
        start,
        max(end, float(t[-1]) if t.size else 0.0),
        "vehicle_status.arming_state",
        "vehicle_status.nav_state",
    )


def _attitude_flag(ulog: Any, vcm: Any) -> Any:
    """vehicle_control_mode.flag_control_attitude_enabled at a time (None where not logged)."""
    key = "flag_control_attitude_enabled"
    if vcm is None or key not in vcm.data or "timestamp" not in vcm.data:
        return lambda t: None
    tv = _seconds(ulog, vcm.data["timestamp"])
    flags = np.asarray(vcm.data[key]).astype(bool)

    def at(t: float) -> bool | None:
        i = int(np.searchsorted(tv, t + 0.5, side="right")) - 1  # the state just after
        return bool(flags[i]) if i >= 0 else None

    return at


def _field(d: Any, field: str, transform: str | None, where: str) -> Array:
    """A field of a message as float64 (``q`` with the quaternion transform: the pitch of
    q[0..3], w x y z)."""
    data = d.data
    if transform == QUAT:
        keys = [f"{field}[{i}]" for i in range(4)]
        if not all(k in data for k in keys):
            raise LogError(
                f"{where}: {d.name} has no quaternion {field}[0..3] for pitch_from_quaternion; "
                f"it has: {', '.join(_names(d))}"
            )
        return pitch_wxyz(*(data[k] for k in keys))
    if transform is not None:
        raise LogError(f"{where}: transform {transform!r} is not known for ULog fields")
    if field not in data:
        raise LogError(f"{where}: {d.name} has no field {field!r}; it has: {', '.join(_names(d))}")
    return np.asarray(data[field], dtype=np.float64)


def _names(d: Any) -> list[str]:
    return [f.field_name for f in d.field_data if f.field_name != "timestamp"][:40]


def _found(sets: dict[str, Any]) -> tuple[dict[str, SignalChoice], dict[str, str]]:
    """Where each signal is in this log (the first of its places that is there)."""
    found: dict[str, SignalChoice] = {}
    missing: dict[str, str] = {}
    for s, places in DEFAULT_SIGNALS.items():
        for msg, field, transform, unit in places:
            d = sets.get(msg)
            key = f"{field}[0]" if transform == QUAT else field
            if d is not None and key in d.data:
                found[s] = SignalChoice(f"{msg}:{field}", unit, transform)
                break
        else:
            where = " or ".join(f"{m}.{f}" for m, f, _, _ in places)
            missing[s] = f"the log has no {where}"
    return found, missing


def _sources(ulog: Any, sets: dict[str, Any], with_fields: bool) -> tuple[SourceInfo, ...]:
    out = []
    span = (float(ulog.last_timestamp) - float(ulog.start_timestamp)) * 1e-6
    for name, d in sorted(sets.items()):
        t = _seconds(ulog, d.data["timestamp"]) if "timestamp" in d.data else np.zeros(0)
        rate = rate_hz(t[(t >= 0) & (t <= span)])  # stamps of 0 (not yet set) say no rate
        fields = None
        cut = False
        if with_fields:
            fl: list[FieldInfo] = []
            for f in d.field_data:
                if f.field_name == "timestamp":
                    continue
                if len(fl) > MAX_FIELDS:  # a format of thousands of fields: listed so far
                    break
                sample = _first(d, f.field_name).item() if f.field_name in d.data else None
                fl.append(FieldInfo(f"{name}:{f.field_name}", f.type_str, sample))
            cut = len(fl) > MAX_FIELDS
            fields = tuple(fl[:MAX_FIELDS])
        out.append(SourceInfo(name, "ULog message", int(t.size), rate, fields, cut))
    return tuple(out)


def read_ulog(
    path: Path, config: LogConfig | ConfigTable | None, salvage: bool, partial: bool
) -> ReadResult:
    """Read a ULog (module docstring); ``config`` None: the log's own config."""
    user_topics: set[str] = set()
    if isinstance(config, LogConfig):
        user_topics = {spec.topic for spec in config.signals.mapped().values()}
    elif isinstance(config, ConfigTable):
        sig = config.data.get("signals")
        if isinstance(sig, dict):
            for v in sig.values():
                src = v.get("source") if isinstance(v, dict) else v
                if isinstance(src, str) and ":" in src:
                    user_topics.add(src.split(":", 1)[0])
    wanted = {m for places in DEFAULT_SIGNALS.values() for m, _, _, _ in places}
    topics = None if partial else sorted(wanted | user_topics | set(TIMELINE_MESSAGES))
    parsed = _parse(path, topics, salvage)
    ulog = parsed.ulog
    notes: list[str] = []
    if ulog.file_corruption:
        if not salvage:
            raise corrupt_refusal(path, "ULog", "pyulog found records it could not parse")
        notes.append("corrupt ULog: used the records pyulog could parse (--salvage)")
    if parsed.kept_bytes is not None and parsed.kept_bytes < parsed.size:
        notes.append(truncation_note("ULog", parsed.kept_bytes, parsed.size))
    sets = _datasets(ulog)
    identity = _identity(ulog)
    params = _parameters(ulog)
    timeline = _timeline(path, ulog, sets)
    found, missing = _found(sets)
    zero = zero_config(path.name, identity, params, found, timeline, missing)
    cfg, used, choices = resolve_config(path, zero, config, partial)

    def read_one(s: str, spec: Any) -> RawSignal:
        where = f"{path}: [signals] {s} = {spec.source!r}"
        d = sets.get(spec.topic)
        if d is None:
            raise LogError(
                missing[s]
                if s in missing and spec.topic in _default_topics(s)
                else f"{where}: the log has no message {spec.topic!r}"
            )
        v = _field(d, spec.field_path, spec.transform, where)
        unit = found[s].unit if s in found and found[s].source == spec.source else ""
        return signal_from_arrays(s, spec, _seconds(ulog, d.data["timestamp"]), v, unit)

    signals: dict[str, RawSignal] = {}
    missing_out: dict[str, str] = {}
    if cfg is None:
        missing_out = {s: zero.problem or "no config" for s in ("theta", "q", "delta", "theta_r")}
    else:
        signals, missing_out = read_mapped(
            path,
            cfg,
            missing,
            partial,
            read_one,
            lambda: not_flown(path, cfg, identity, params, timeline),
        )
    raw = RawLog(
        str(path),
        "ulog",
        signals,
        _sources(ulog, sets, partial),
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


def _default_topics(signal: str) -> set[str]:
    return {m for m, _, _, _ in DEFAULT_SIGNALS[signal]}
