"""Write flight logs: CSV, MCAP with ROS 2 messages, MCAP with JSON messages.

Every writer writes beside the target and renames, so a failure never leaves half a file.
MCAP files carry an ``auvid`` metadata record with the config that reads them back.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import IO, Any

import numpy as np

from auvid.errors import AuvidError
from auvid.logs.flightlog import FlightLog
from auvid.output import check_target, write_atomic, write_bytes

__all__ = [
    "write_csv",
    "write_mcap_ros2",
    "write_mcap_json",
    "ros2_config",
    "json_config",
    "csv_config",
    "write_log",
    "check_log_target",
    "embedded_record",
    "IMU_MSGDEF",
    "FLOAT64_MSGDEF",
]

IMU_MSGDEF = """std_msgs/Header header
geometry_msgs/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
"""
FLOAT64_MSGDEF = "float64 data\n"

T0_NS = 1_765_000_000_000_000_000  # log times start at a fixed epoch: deterministic files
# IMU stamps are jittered by up to 2 ms, or a tenth of the period at high rates, so that
# they stay in order at any rate auvid simulates.
JITTER_S = 0.002


def embedded_record(config: dict[str, Any]) -> dict[str, str]:
    """The ``auvid`` metadata record: the config's JSON and its SHA-256, which readers
    check, so a changed digit is an error rather than a different controller."""
    from auvid.logs.readers.mcap.embedded import CHECKSUM_KEY, config_checksum

    text = json.dumps(config)
    return {"config": text, CHECKSUM_KEY: config_checksum(text)}


def csv_config(name: str, controller: dict[str, Any]) -> dict[str, Any]:
    return {
        "name": name,
        "signals": {
            "unit": "deg",
            "time": "t",
            "theta": "theta",
            "q": "q",
            "delta": "delta",
            "theta_r": "theta_r",
        },
        "controller": controller,
    }


def ros2_config(name: str, controller: dict[str, Any]) -> dict[str, Any]:
    """REP-103 body frame (x forward, y left, z up): nose-up pitch is a negative rotation
    about y, hence scale = -1 on the IMU's pitch and pitch rate."""
    return {
        "name": name,
        "signals": {
            "unit": "rad",
            "time": "t",
            "theta": {
                "source": "/imu/data:orientation",
                "transform": "pitch_from_quaternion",
                "scale": -1.0,
            },
            "q": {"source": "/imu/data:angular_velocity.y", "scale": -1.0},
            "delta": "/fin/elevator:data",
            "theta_r": "/guidance/pitch_ref:data",
        },
        "controller": controller,
    }


def json_config(name: str, controller: dict[str, Any]) -> dict[str, Any]:
    return {
        "name": name,
        "signals": {
            "unit": "deg",
            "time": "t",
            "theta": "/pitch_axis:theta_deg",
            "q": "/pitch_axis:q_dps",
            "delta": "/pitch_axis:fin_deg[0]",
            "theta_r": "/pitch_axis:theta_ref_deg",
        },
        "controller": controller,
    }


def _theta_r(log: FlightLog) -> np.ndarray:
    if log.theta_r is None:
        raise AuvidError(f"{log.path}: has no theta_r; the log writers write closed-loop logs")
    return log.theta_r


def write_csv(path: Path, log: FlightLog) -> Path:
    d = math.degrees
    theta_r = _theta_r(log)
    lines = ["t,theta,q,delta,theta_r"]
    for k in range(log.t.size):
        lines.append(
            f"{log.t[k]:.4f},{d(log.theta[k]):.6f},{d(log.q[k]):.6f},{d(log.delta[k]):.6f},"
            f"{d(theta_r[k]):.6f}"
        )
    data = ("\n".join(lines) + "\n").encode()
    return write_bytes(path, data)


def _log_times(log: FlightLog, jitter_s: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed + 7919)
    t = log.t + rng.uniform(-jitter_s, jitter_s, log.t.size) if jitter_s > 0 else log.t
    ns = T0_NS + np.round(t * 1e9).astype(np.int64)
    if np.any(np.diff(ns) <= 0):
        raise AuvidError(f"jitter {jitter_s} s is too large for {log.rate_hz} Hz samples")
    return ns


def write_mcap_ros2(
    path: Path,
    log: FlightLog,
    config: dict[str, Any],
    jitter_s: float | None = None,
    seed: int = 0,
) -> Path:
    """sensor_msgs/msg/Imu on /imu/data, std_msgs/msg/Float64 on /fin/elevator and
    /guidance/pitch_ref; IMU stamps jittered by up to ``jitter_s`` (default: 2 ms, at most a
    tenth of the sample period)."""
    from mcap_ros2.writer import Writer

    if jitter_s is None:
        jitter_s = min(JITTER_S, 0.1 / log.rate_hz)
    ns = _log_times(log, jitter_s, seed)
    theta_r = _theta_r(log)
    cov = [0.0] * 9

    def write(f: IO[bytes]) -> None:
        w = Writer(f, chunk_size=64 * 1024)  # small chunks: a damaged file loses little
        imu = w.register_msgdef("sensor_msgs/msg/Imu", IMU_MSGDEF)
        f64 = w.register_msgdef("std_msgs/msg/Float64", FLOAT64_MSGDEF)
        for k in range(log.t.size):
            # ROS body frame: nose-up pitch is a negative rotation about y.
            half = -0.5 * float(log.theta[k])
            stamp = int(ns[k])
            msg = {
                "header": {
                    "stamp": {"sec": stamp // 10**9, "nanosec": stamp % 10**9},
                    "frame_id": "base_link",
                },
                "orientation": {"x": 0.0, "y": math.sin(half), "z": 0.0, "w": math.cos(half)},
                "orientation_covariance": cov,
                "angular_velocity": {"x": 0.0, "y": -float(log.q[k]), "z": 0.0},
                "angular_velocity_covariance": cov,
                "linear_acceleration": {"x": 0.0, "y": 0.0, "z": 9.81},
                "linear_acceleration_covariance": cov,
            }
            w.write_message("/imu/data", imu, msg, log_time=stamp, publish_time=stamp)
            tk = int(T0_NS + round(log.t[k] * 1e9))
            w.write_message("/fin/elevator", f64, {"data": float(log.delta[k])}, log_time=tk)
            w.write_message("/guidance/pitch_ref", f64, {"data": float(theta_r[k])}, log_time=tk)
        w.add_metadata("auvid", embedded_record(config))
        w.finish()

    return write_atomic(path, write)


def write_mcap_json(path: Path, log: FlightLog, config: dict[str, Any]) -> Path:
    """One JSON topic /pitch_axis with theta_deg, q_dps, fin_deg (an array) and theta_ref_deg."""
    from mcap.writer import Writer

    ns = _log_times(log, 0.0, 0)
    theta_r = _theta_r(log)

    def write(f: IO[bytes]) -> None:
        w = Writer(f, chunk_size=64 * 1024)  # small chunks: a damaged file loses little
        w.start(profile="", library="auvid")
        schema = w.register_schema(
            name="auvid.PitchAxis",
            encoding="jsonschema",
            data=json.dumps(
                {
                    "type": "object",
                    "properties": {
                        "theta_deg": {"type": "number"},
                        "q_dps": {"type": "number"},
                        "fin_deg": {"type": "array", "items": {"type": "number"}},
                        "theta_ref_deg": {"type": "number"},
                    },
                }
            ).encode(),
        )
        ch = w.register_channel(topic="/pitch_axis", message_encoding="json", schema_id=schema)
        d = math.degrees
        for k in range(log.t.size):
            body = {
                "theta_deg": round(d(log.theta[k]), 6),
                "q_dps": round(d(log.q[k]), 6),
                "fin_deg": [round(d(log.delta[k]), 6), 0.0],
                "theta_ref_deg": round(d(theta_r[k]), 6),
            }
            w.add_message(
                channel_id=ch,
                log_time=int(ns[k]),
                publish_time=int(ns[k]),
                data=json.dumps(body).encode(),
                sequence=k,
            )
        w.add_metadata("auvid", embedded_record(config))
        w.finish()

    return write_atomic(path, write)


def check_log_target(path: Path, encoding: str = "ros2") -> Path:
    """Refuse, before any work, a log that :func:`write_log` could not write."""
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".mcap"):
        raise AuvidError(f"--out {path}: name the log .mcap or .csv")
    if encoding not in ("ros2", "json"):
        raise AuvidError(f"--encoding {encoding!r}: use ros2 or json")
    if suffix == ".csv" and encoding == "json":
        raise AuvidError(
            f"--encoding json: {path} is a CSV, which has no message encoding; name it .mcap "
            "for JSON messages"
        )
    return check_target(path, "--out")


def write_log(
    path: Path,
    log: FlightLog,
    name: str,
    controller: dict[str, Any],
    encoding: str = "ros2",
    seed: int = 0,
) -> Path:
    """Write ``log`` by the file's suffix: .csv, or .mcap with ROS 2 or JSON messages."""
    check_log_target(path, encoding)
    if not np.all(np.isfinite([log.theta, log.q, log.delta, _theta_r(log)])):
        raise AuvidError(f"{path}: the simulated signals are not all finite; no log written")
    if path.suffix.lower() == ".csv":
        return write_csv(path, log)
    if encoding == "ros2":
        return write_mcap_ros2(path, log, ros2_config(name, controller), seed=seed)
    if encoding == "json":
        return write_mcap_json(path, log, json_config(name, controller))
    raise AuvidError(f"--encoding {encoding!r}: use ros2 or json")
