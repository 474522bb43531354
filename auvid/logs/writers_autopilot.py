"""Write autopilot logs: a flight as PX4's ULog and as ArduPilot's DataFlash, by the formats'
published specifications, with parameters, arming, modes and in-flight parameter changes.

For tests, samples and benchmarks: a flight simulated under a preset law
(:func:`auvid.synth.simulate_flight`) written so that pyulog and pymavlink read it as they
read an autopilot's own log.

- ULog (PX4's "ULog File Format" page): the 16-byte header (``ULog\\x01\\x12\\x35``, version 1,
  start time in us), a flag-bits message, then the definitions (``I`` info, ``F`` formats,
  ``P`` parameters) and the data (``A`` subscriptions, ``D`` data, ``P`` changed parameters,
  ``L`` log text); every message a 3-byte header (uint16 size, uint8 type).
- DataFlash (ArduPilot's AP_Logger): records of ``\\xa3\\x95`` and a type byte, each type
  declared by an FMT record (type, length, name, format characters, columns), its units and
  multipliers by UNIT, MULT and FMTU records.

Messages are laid out with numpy, one fixed-size array per message type, interleaved in
time order, so that an hour's log is written in seconds. :func:`filler_rate` adds the
other messages an autopilot logs at its default rates (for a log of realistic size).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.output import write_bytes

__all__ = [
    "AutopilotFlight",
    "write_ulog",
    "write_dataflash",
    "ULOG_MAGIC",
    "DATAFLASH_HEAD",
]

Array = NDArray[np.float64]
ULOG_MAGIC = b"ULog\x01\x12\x35"
DATAFLASH_HEAD = b"\xa3\x95"


@dataclass(frozen=True)
class AutopilotFlight:
    """A flight as an autopilot logs it: stamps ``t_s`` (s from the log's start), theta,
    q, theta_r (rad, rad/s) and the command (normalised) at each, the parameters at the
    start, when it was armed (``armed_s``: start, end), the modes ((t_s, number) in time
    order) and the parameter changes in flight ((t_s, name, value))."""

    t_s: Array
    theta: Array
    q: Array
    theta_r: Array
    command: Array
    parameters: dict[str, float]
    armed_s: tuple[float, float] | None
    modes: tuple[tuple[float, int], ...] = ()
    changes: tuple[tuple[float, str, float], ...] = ()
    firmware: str = ""
    mav_type: int = 12
    extra: dict[str, str] = field(default_factory=dict)


# --- laying out messages --------------------------------------------------------------------


@dataclass
class _Stream:
    """Messages of one kind: each message's time (us) and its bytes, all of one size."""

    t_us: NDArray[np.int64]
    rows: NDArray[np.uint8]  # (n, size)


def _records(dtype: np.dtype, fields: dict[str, object], n: int) -> NDArray[np.uint8]:
    arr = np.zeros(n, dtype=dtype)
    for k, v in fields.items():
        arr[k] = v
    return arr.view(np.uint8).reshape(n, dtype.itemsize)


def _interleave(streams: Sequence[_Stream]) -> bytes:
    """All messages in time order (stable: a stream given first goes first at a tie)."""
    streams = [s for s in streams if s.t_us.size]
    if not streams:
        return b""
    t = np.concatenate([s.t_us for s in streams])
    which = np.concatenate([np.full(s.t_us.size, i) for i, s in enumerate(streams)])
    row = np.concatenate([np.arange(s.t_us.size) for s in streams])
    order = np.lexsort((which, t))
    sizes = np.array([s.rows.shape[1] for s in streams])[which[order]]
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    out = np.zeros(int(sizes.sum()), dtype=np.uint8)
    pos = np.empty(t.size, dtype=np.int64)
    pos[order] = starts
    for i, s in enumerate(streams):
        p = pos[which == i]
        r = row[which == i]
        for k in range(s.rows.shape[1]):
            out[p + k] = s.rows[r, k]
    return out.tobytes()


# --- ULog ---------------------------------------------------------------------------------

_ULOG_TYPES = {"uint8_t": "u1", "uint64_t": "<u8", "float": "<f4", "int32_t": "<i4"}


def _ulog_msg(kind: bytes, body: bytes) -> bytes:
    return struct.pack("<HB", len(body), kind[0]) + body


def _ulog_kv(type_and_name: str, value: bytes) -> bytes:
    key = type_and_name.encode()
    return bytes([len(key)]) + key + value


def _ulog_param(name: str, value: float) -> bytes:
    if float(value).is_integer() and (name.startswith("MAV_") or name.startswith("SYS_")):
        return _ulog_msg(b"P", _ulog_kv(f"int32_t {name}", struct.pack("<i", int(value))))
    return _ulog_msg(b"P", _ulog_kv(f"float {name}", struct.pack("<f", value)))


def _ulog_topic(
    msg_id: int, fields: list[tuple[str, str, int]], t_us: NDArray[np.int64], values: dict
) -> _Stream:
    """``D`` messages of one subscription: header, msg_id, then the fields packed."""
    spec: list[tuple[Any, ...]] = [
        ("size", "<u2"),
        ("type", "u1"),
        ("msg_id", "<u2"),
        ("timestamp", "<u8"),
    ]
    for type_name, name, count in fields:
        base = _ULOG_TYPES[type_name]
        spec.append((name, base, (count,)) if count > 1 else (name, base))
    dt = np.dtype(spec)
    n = int(t_us.size)
    vals: dict[str, object] = {
        "size": dt.itemsize - 3,
        "type": ord("D"),
        "msg_id": msg_id,
        "timestamp": t_us,
        **values,
    }
    return _Stream(t_us, _records(dt, vals, n))


def _ulog_format(name: str, fields: list[tuple[str, str, int]]) -> bytes:
    parts = ["uint64_t timestamp"]
    for type_name, fname, count in fields:
        parts.append(f"{type_name}[{count}] {fname}" if count > 1 else f"{type_name} {fname}")
    return _ulog_msg(b"F", f"{name}:{';'.join(parts)};".encode())


def write_ulog(
    path: Path,
    flight: AutopilotFlight,
    *,
    start_us: int = 10_000_000,
    legacy_names: bool = False,
    filler_bytes_per_s: float = 0.0,
) -> Path:
    """Write ``flight`` as a PX4 ULog: vehicle_attitude (q, w x y z), vehicle_angular_velocity
    (xyz), vehicle_attitude_setpoint (q_d), vehicle_torque_setpoint (xyz), vehicle_status
    (arming_state, nav_state), the parameters and their changes. ``legacy_names``: the older
    layout instead (vehicle_attitude.pitchspeed, vehicle_attitude_setpoint.pitch_body,
    actuator_controls_0.control). ``filler_bytes_per_s``: other topics (sensor_combined at
    the rate that makes this many bytes per second), for a log of realistic size."""
    f = flight
    t_us = start_us + np.round(f.t_s * 1e6).astype(np.int64)
    half = 0.5 * f.theta
    quat = np.stack([np.cos(half), np.zeros_like(half), np.sin(half), np.zeros_like(half)], 1)
    half_r = 0.5 * f.theta_r
    quat_r = np.stack([np.cos(half_r), np.zeros_like(half_r), np.sin(half_r), 0 * half_r], 1)
    xyz = np.stack([np.zeros_like(f.q), f.q, np.zeros_like(f.q)], 1)
    cmd = np.stack([np.zeros_like(f.q), f.command, np.zeros_like(f.q)], 1)
    topics: list[tuple[str, list[tuple[str, str, int]], dict, NDArray[np.int64]]] = []
    if legacy_names:
        topics.append(
            (
                "vehicle_attitude",
                [("float", "q", 4), ("float", "pitchspeed", 1)],
                {"q": quat, "pitchspeed": f.q},
                t_us,
            )
        )
        topics.append(
            (
                "vehicle_attitude_setpoint",
                [("float", "pitch_body", 1)],
                {"pitch_body": f.theta_r},
                t_us,
            )
        )
        ctl = np.zeros((f.q.size, 8))
        ctl[:, 1] = f.command
        topics.append(("actuator_controls_0", [("float", "control", 8)], {"control": ctl}, t_us))
    else:
        topics.append(("vehicle_attitude", [("float", "q", 4)], {"q": quat}, t_us))
        topics.append(("vehicle_angular_velocity", [("float", "xyz", 3)], {"xyz": xyz}, t_us))
        topics.append(("vehicle_attitude_setpoint", [("float", "q_d", 4)], {"q_d": quat_r}, t_us))
        topics.append(("vehicle_torque_setpoint", [("float", "xyz", 3)], {"xyz": cmd}, t_us))
    st_t, arming, nav = _status(f, start_us)
    topics.append(
        (
            "vehicle_status",
            [
                ("uint8_t", "arming_state", 1),
                ("uint8_t", "nav_state", 1),
                ("uint8_t", "vehicle_type", 1),
            ],
            {"arming_state": arming, "nav_state": nav, "vehicle_type": 1},
            st_t,
        )
    )
    if filler_bytes_per_s > 0:
        size = 3 + 2 + 8 + 4 * 10
        rate = filler_bytes_per_s / size
        ft = start_us + np.round(np.arange(0, f.t_s[-1], 1.0 / rate) * 1e6).astype(np.int64)
        topics.append(
            (
                "sensor_combined",
                [("float", "gyro_rad", 3), ("float", "accelerometer_m_s2", 7)],
                {"gyro_rad": 0.0},
                ft,
            )
        )
    out = bytearray(ULOG_MAGIC + b"\x01" + struct.pack("<Q", start_us))
    out += _ulog_msg(b"B", bytes(8) + bytes(8) + bytes(24))
    info = {"sys_name": "PX4", "ver_hw": "AUVID_SIM", "ver_sw": "0123456789abcdef" * 2 + "01234567"}
    for k, v in info.items():
        out += _ulog_msg(b"I", _ulog_kv(f"char[{len(v)}] {k}", v.encode()))
    release = f.extra.get("ver_sw_release")
    out += _ulog_msg(
        b"I", _ulog_kv("uint32_t ver_sw_release", struct.pack("<I", int(release or 0x010F00FF)))
    )
    for name, fields, _, _ in topics:
        out += _ulog_format(name, fields)
    params = {"MAV_TYPE": float(f.mav_type), **f.parameters}
    for pname, pvalue in params.items():
        out += _ulog_param(pname, pvalue)
    for i, (name, _, _, _) in enumerate(topics):
        out += _ulog_msg(b"A", struct.pack("<BH", 0, i) + name.encode())
    streams = [_ulog_topic(i, fields, t, vals) for i, (_, fields, vals, t) in enumerate(topics)]
    for tc, name, value in f.changes:
        msg = np.frombuffer(_ulog_param(name, value), dtype=np.uint8)
        streams.append(_Stream(np.array([start_us + int(tc * 1e6)]), msg.reshape(1, -1)))
    out += _interleave(streams)
    return write_bytes(path, bytes(out), "ULog")


def _status(
    f: AutopilotFlight, start_us: int
) -> tuple[NDArray[np.int64], NDArray[np.uint8], NDArray[np.uint8]]:
    """vehicle_status at 2 Hz (and at each change): arming_state 1 standby / 2 armed and
    nav_state."""
    ts = set(np.arange(0.0, float(f.t_s[-1]), 0.5).tolist())
    if f.armed_s is not None:
        ts |= set(f.armed_s)
    ts |= {t for t, _ in f.modes}
    t = np.array(sorted(ts))
    armed = np.zeros(t.size, dtype=np.uint8) + 1
    if f.armed_s is not None:
        armed[(t >= f.armed_s[0]) & (t < f.armed_s[1])] = 2
    nav = np.zeros(t.size, dtype=np.uint8)
    for tm, n in f.modes:
        nav[t >= tm] = n
    return start_us + np.round(t * 1e6).astype(np.int64), armed, nav


# --- DataFlash ------------------------------------------------------------------------------

_DF_NUMPY = {
    "Q": "<u8",
    "c": "<i2",
    "C": "<u2",
    "f": "<f4",
    "B": "u1",
    "b": "i1",
    "I": "<u4",
    "d": "<f8",
    "N": "S16",
    "Z": "S64",
    "M": "u1",
    "n": "S4",
    "h": "<i2",
    "H": "<u2",
    "i": "<i4",
}


@dataclass(frozen=True)
class _DFType:
    type: int
    name: str
    format: str
    columns: tuple[str, ...]
    units: str
    mults: str

    def dtype(self) -> np.dtype:
        spec = [("h1", "u1"), ("h2", "u1"), ("type", "u1")]
        spec += [(c, _DF_NUMPY[ch]) for c, ch in zip(self.columns, self.format, strict=True)]
        return np.dtype(spec)

    def rows(self, n: int, **values: object) -> NDArray[np.uint8]:
        return _records(self.dtype(), {"h1": 0xA3, "h2": 0x95, "type": self.type, **values}, n)


def _df_types(att_floats: bool) -> dict[str, _DFType]:
    att_fmt = "Qffffffff" if att_floats else "QccccCCCC"
    types = [
        _DFType(
            128, "FMT", "BBnNZ", ("Type", "Length", "Name", "Format", "Columns"), "-----", "-----"
        ),
        _DFType(177, "FMTU", "QBNN", ("TimeUS", "FmtType", "UnitIds", "MultIds"), "s---", "F---"),
        _DFType(178, "UNIT", "QbZ", ("TimeUS", "Id", "Label"), "s--", "F--"),
        _DFType(179, "MULT", "Qbd", ("TimeUS", "Id", "Mult"), "s--", "F--"),
        _DFType(64, "PARM", "QNf", ("TimeUS", "Name", "Value"), "s--", "F--"),
        _DFType(65, "MSG", "QZ", ("TimeUS", "Message"), "s-", "F-"),
        _DFType(66, "MODE", "QMBB", ("TimeUS", "Mode", "ModeNum", "Rsn"), "s---", "F---"),
        _DFType(
            67,
            "ARM",
            "QBIBB",
            ("TimeUS", "ArmState", "ArmChecks", "Forced", "Method"),
            "s----",
            "F----",
        ),
        _DFType(68, "EV", "QB", ("TimeUS", "Id"), "s-", "F-"),
        _DFType(
            30,
            "ATT",
            att_fmt,
            ("TimeUS", "DesRoll", "Roll", "DesPitch", "Pitch", "DesYaw", "Yaw", "ErrRP", "ErrYaw"),
            "sddddhhdh",
            "F" + ("0" if att_floats else "B") * 8,
        ),
        _DFType(
            31,
            "RATE",
            "Qfffffffff",
            ("TimeUS", "RDes", "R", "ROut", "PDes", "P", "POut", "YDes", "Y", "YOut"),
            "skk-kk-kk-",
            "F000000000",
        ),
        _DFType(
            32,
            "IMU",
            "QBffffff",
            ("TimeUS", "I", "GyrX", "GyrY", "GyrZ", "AccX", "AccY", "AccZ"),
            "s#EEEooo",
            "F-000000",
        ),
        _DFType(
            33,
            "XKF1",
            "QBfffffffffffff",
            (
                "TimeUS",
                "C",
                "Roll",
                "Pitch",
                "Yaw",
                "VN",
                "VE",
                "VD",
                "dPD",
                "PN",
                "PE",
                "PD",
                "GX",
                "GY",
                "GZ",
            ),
            "s#dddnnnnmmmkkk",
            "F-0000000000000",
        ),
    ]
    return {t.name: t for t in types}


_DF_UNITS = {
    "-": "",
    "s": "s",
    "d": "deg",
    "h": "degheading",
    "k": "deg/s",
    "E": "rad/s",
    "o": "m/s/s",
    "n": "m/s",
    "m": "m",
    "#": "instance",
}
_DF_MULTS = {"-": 0.0, "0": 1.0, "B": 1e-2, "F": 1e-6}


def write_dataflash(
    path: Path,
    flight: AutopilotFlight,
    *,
    start_us: int = 5_000_000,
    imu_rate_hz: float = 25.0,
    att_floats: bool = False,
    filler_bytes_per_s: float = 0.0,
) -> Path:
    """Write ``flight`` as an ArduPilot DataFlash log: ATT (Pitch, DesPitch in centidegrees,
    or degrees as floats with ``att_floats``, as ArduSub 4.5 and later log it), RATE (P in
    deg/s, POut the normalised command), IMU (GyrY, rad/s, at ``imu_rate_hz``), PARM, MSG
    (``flight.firmware``), MODE, ARM and EV, with FMT, FMTU, UNIT and MULT declaring them.
    ``filler_bytes_per_s``: XKF1 records at the rate that makes this many bytes per second
    (for a log of realistic size)."""
    f = flight
    types = _df_types(att_floats)

    def us(s: Any) -> NDArray[np.int64]:
        return start_us + np.round(np.asarray(s, dtype=np.float64) * 1e6).astype(np.int64)

    head = _df_head(types, f, start_us)
    t_head = np.zeros(0, dtype=np.int64)
    streams: list[_Stream] = [_Stream(t_head, np.zeros((0, 1), np.uint8))]
    t = us(f.t_s)
    deg = np.degrees
    att = {"DesPitch": deg(f.theta_r), "Pitch": deg(f.theta)}
    if not att_floats:
        att = {k: np.round(v * 100) for k, v in att.items()}
    streams.append(_Stream(t, types["ATT"].rows(t.size, TimeUS=t, **att)))
    streams.append(
        _Stream(t, types["RATE"].rows(t.size, TimeUS=t, PDes=0.0, P=deg(f.q), POut=f.command))
    )
    ti = np.arange(float(f.t_s[0]), float(f.t_s[-1]), 1.0 / imu_rate_hz)
    gy = np.interp(ti, f.t_s, f.q)
    streams.append(_Stream(us(ti), types["IMU"].rows(ti.size, TimeUS=us(ti), I=0, GyrY=gy)))
    if f.armed_s is not None:
        ta = us(list(f.armed_s))
        streams.append(_Stream(ta, types["ARM"].rows(2, TimeUS=ta, ArmState=[1, 0], Method=[1, 1])))
        streams.append(_Stream(ta, types["EV"].rows(2, TimeUS=ta, Id=[10, 11])))
    if f.modes:
        tm = us([m for m, _ in f.modes])
        numbers = [n for _, n in f.modes]
        streams.append(
            _Stream(
                tm,
                types["MODE"].rows(len(numbers), TimeUS=tm, Mode=numbers, ModeNum=numbers, Rsn=1),
            )
        )
    for tc, name, value in f.changes:
        tcu = us([tc])
        streams.append(
            _Stream(tcu, types["PARM"].rows(1, TimeUS=tcu, Name=name.encode(), Value=value))
        )
    if filler_bytes_per_s > 0:
        rate = filler_bytes_per_s / types["XKF1"].dtype().itemsize
        tf = us(np.arange(0.0, float(f.t_s[-1]), 1.0 / rate))
        streams.append(_Stream(tf, types["XKF1"].rows(tf.size, TimeUS=tf, C=0)))
    body = b"".join(head) + _interleave(streams)
    return write_bytes(path, body, "DataFlash")


def _df_head(types: dict[str, _DFType], f: AutopilotFlight, start_us: int) -> list[bytes]:
    """A DataFlash log's head: FMT of every type, UNIT, MULT and FMTU, the firmware's MSG and
    the parameters (PARM) as the log starts."""
    head: list[bytes] = []
    fmt = types["FMT"]
    for ty in types.values():
        head.append(
            fmt.rows(
                1,
                Type=ty.type,
                Length=ty.dtype().itemsize,
                Name=ty.name.encode(),
                Format=ty.format.encode(),
                Columns=",".join(ty.columns).encode(),
            ).tobytes()
        )
    for uid, label in _DF_UNITS.items():
        head.append(
            types["UNIT"].rows(1, TimeUS=start_us, Id=ord(uid), Label=label.encode()).tobytes()
        )
    for mid, mult in _DF_MULTS.items():
        head.append(types["MULT"].rows(1, TimeUS=start_us, Id=ord(mid), Mult=mult).tobytes())
    for ty in types.values():
        if ty.name != "FMT":
            head.append(
                types["FMTU"]
                .rows(
                    1,
                    TimeUS=start_us,
                    FmtType=ty.type,
                    UnitIds=ty.units.encode(),
                    MultIds=ty.mults.encode(),
                )
                .tobytes()
            )
    head.append(types["MSG"].rows(1, TimeUS=start_us, Message=f.firmware.encode()).tobytes())
    names = list(f.parameters)
    head.append(
        types["PARM"]
        .rows(
            len(names),
            TimeUS=start_us,
            Name=np.array([n.encode() for n in names], dtype="S16"),
            Value=np.array([f.parameters[n] for n in names]),
        )
        .tobytes()
    )
    return head


def quaternion_pitch_check(theta: float) -> float:
    """The pitch a ULog reader takes from the quaternion written for ``theta`` (a check)."""
    w, y = math.cos(theta / 2), math.sin(theta / 2)
    return math.asin(2 * w * y)
