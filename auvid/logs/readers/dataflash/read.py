"""A DataFlash log read: its records indexed (:mod:`~.records`), the parameters, who wrote
it, arming and mode, the signals and the log's own config.

Times are seconds on the log's own clock (TimeUS) from its first timed record. A log cut
off mid-write is read to its last whole record, with a note of what was lost; bytes inside
the log that belong to no record (a corrupt stretch the indexer skipped) need ``salvage``.
"""

from __future__ import annotations

import math
import re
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
    corrupt_refusal,
    percent,
    rate_hz,
    signal_from_arrays,
    truncation_note,
)
from auvid.logs.readers.dataflash.records import DataFlashIndex, Records, open_index
from auvid.logs.readers.zeroconfig import (
    SignalChoice,
    not_flown,
    read_mapped,
    resolve_config,
    zero_config,
)

__all__ = ["read_dataflash", "VEHICLES", "EV_ARMED", "EV_DISARMED"]

Array = NDArray[np.float64]
DEG = math.pi / 180.0
# firmware name in the first MSG -> (autopilot, vehicle type, MAV_TYPE)
VEHICLES = {
    "ArduSub": ("ArduSub", "submarine", 12),
    "ArduCopter": ("ArduCopter", "multicopter", 2),
    "ArduPlane": ("ArduPlane", "fixed wing", 1),
    "ArduRover": ("ArduRover", "ground rover", 10),
    "Rover": ("ArduRover", "ground rover", 10),
    "APM:Copter": ("ArduCopter", "multicopter", 2),
    "APM:Plane": ("ArduPlane", "fixed wing", 1),
}
_FIRMWARE = re.compile(
    r"^(ArduSub|ArduCopter|ArduPlane|ArduRover|Rover|APM:Copter|APM:Plane)\s+(\S.*)$"
)
EV_ARMED, EV_DISARMED = 10, 11  # AP_Logger's LogEvent
ELEVATOR = 19  # SERVOn_FUNCTION of the elevator
SIGNAL_TYPES = ("ATT", "RATE", "IMU", "RCOU", "PIDP")
TIMELINE_TYPES = ("PARM", "MODE", "ARM", "EV", "MSG", "VER")


def _times(rec: Records) -> Array:
    """TimeUS in s: FMTU gives it the unit s with the multiplier 1e-6 (applied), or no
    unit (then it is microseconds, as its name says)."""
    t = np.asarray(rec.columns["TimeUS"], dtype=np.float64)
    return t if rec.units.get("TimeUS") == "s" else t * 1e-6


def _t0(index: DataFlashIndex) -> float:
    """The log's first time (s): the earliest TimeUS of the records auvid reads."""
    firsts = []
    for name in (*SIGNAL_TYPES, *TIMELINE_TYPES):
        rec = index.records(name, ["TimeUS"]) if "TimeUS" in index.columns_of(name) else None
        if rec is not None and rec.count:
            firsts.append(float(np.min(_times(rec))))
    return min(firsts) if firsts else 0.0


def _identity(index: DataFlashIndex, params: dict[str, float]) -> AutopilotIdentity:
    msgs = index.records("MSG", ["Message"])
    for text in msgs.columns["Message"] if msgs is not None else []:
        m = _FIRMWARE.match(text.strip())
        if m:
            who, vtype, mav = VEHICLES[m.group(1)]
            frame = params.get("FRAME_CONFIG" if who == "ArduSub" else "FRAME_CLASS")
            if frame is not None:
                vtype = f"{vtype}, FRAME_{'CONFIG' if who == 'ArduSub' else 'CLASS'} {frame:g}"
            return AutopilotIdentity(
                who, m.group(2), vtype, mav, {"autopilot": "MSG", "firmware": "MSG"}
            )
    # no version message: tell the vehicle by the parameters only it has
    for who, key in (("ArduSub", "SURFACE_DEPTH"), ("ArduPlane", "PTCH_RATE_P")):
        if key in params:
            _, vtype, mav = VEHICLES[who]
            return AutopilotIdentity(who, None, vtype, mav, {"autopilot": f"PARM {key}"})
    return AutopilotIdentity("ArduPilot", None, None, None, {"autopilot": "DataFlash format"})


def _parameters(index: DataFlashIndex, t0: float) -> LogParameters:
    rec = index.records("PARM", ["TimeUS", "Name", "Value"])
    initial: dict[str, float] = {}
    changes: list[ParameterChange] = []
    nonfinite: list[ParameterChange] = []
    if rec is not None:
        t = _times(rec) - t0
        # PARM.Value is a float32: each distinct value as its shortest decimal, once
        distinct, inverse = np.unique(np.asarray(rec["Value"], np.float32), return_inverse=True)
        shortest = np.array([float(str(v)) for v in distinct], dtype=np.float64)
        values = shortest[inverse.reshape(-1)].tolist() if len(distinct) else []
        for ti, name, v in zip(t.tolist(), rec["Name"], values, strict=False):
            if not name:
                continue
            if not math.isfinite(v):  # kept aside: a law that flies it is refused naming it
                nonfinite.append(ParameterChange(name, v, float(ti)))
            elif name in initial:
                changes.append(ParameterChange(name, v, float(ti)))
            else:
                initial[name] = v
    return LogParameters(initial, tuple(changes), "PARM", tuple(nonfinite))


def _timeline(
    path: Path, index: DataFlashIndex, identity: AutopilotIdentity, t0: float
) -> Timeline:
    from auvid.logs.flying import mode_table

    starts, ends = [], []
    for name in (*SIGNAL_TYPES, *TIMELINE_TYPES):
        rec = index.records(name, ["TimeUS"]) if "TimeUS" in index.columns_of(name) else None
        if rec is not None and rec.count:
            starts.append(float(np.min(_times(rec))) - t0)
            ends.append(float(np.max(_times(rec))) - t0)
    start, end = (min(starts), max(ends)) if starts else (0.0, 0.0)
    arming: list[ArmingChange] = [ArmingChange(start, False)]
    arm = index.records("ARM", ["TimeUS", "ArmState"])
    mode = index.records("MODE", None)
    ev_count = index.count("EV") if arm is None or not arm.count else 0
    check_changes(
        path,
        arm.count if arm is not None and arm.count else ev_count,
        mode.count if mode is not None else 0,
        "ARM, EV and MODE records",
    )
    source = "ARM.ArmState"
    if arm is not None and arm.count:
        for ti, state in zip(_times(arm) - t0, arm["ArmState"], strict=False):
            arming.append(ArmingChange(float(ti), bool(state)))
    else:
        ev = index.records("EV", ["TimeUS", "Id"])
        source = "EV" if ev is not None else "no ARM or EV record"
        if ev is not None:
            for ti, i in zip(_times(ev) - t0, ev["Id"], strict=False):
                if int(i) in (EV_ARMED, EV_DISARMED):
                    arming.append(ArmingChange(float(ti), int(i) == EV_ARMED))
    table = mode_table(identity) or {}
    modes = []
    if mode is not None:
        numbers = mode.columns.get("ModeNum")
        if numbers is None:
            numbers = mode.columns.get("Mode", [])
        for ti, n in zip(_times(mode) - t0, numbers, strict=False):
            k = int(n)
            modes.append(ModeChange(float(ti), table.get(k, (f"mode {k}", False))[0], k))
    return Timeline(tuple(arming), tuple(modes), start, end, source, "MODE.ModeNum")


def _elevator_channel(params: dict[str, float]) -> int | None:
    for n in range(1, 33):
        if params.get(f"SERVO{n}_FUNCTION") == ELEVATOR:
            return n
    return None


def _found(
    index: DataFlashIndex, identity: AutopilotIdentity, params: dict[str, float]
) -> tuple[dict[str, SignalChoice], dict[str, str]]:
    """Where each signal is, with the scale from the log's unit to rad (rad/s)."""
    found: dict[str, SignalChoice] = {}
    missing: dict[str, str] = {}

    def unit_of(name: str, col: str) -> str | None:
        if col not in index.columns_of(name) or not index.count(name):
            return None
        rec = index.records(name, [col])
        return rec.units.get(col, "") if rec is not None else None

    def choose(signal: str, places: list[tuple[str, str]]) -> None:
        for name, col in places:
            unit = unit_of(name, col)
            if unit is None:
                continue
            scale = {"deg": DEG, "deg/s": DEG, "cdeg": DEG / 100, "cdeg/s": DEG / 100}.get(
                unit, 1.0
            )
            if not unit:
                unit = "normalised" if col.endswith("Out") else "as logged"
            found[signal] = SignalChoice(f"{name}:{col}", unit, None, scale)
            return
        missing[signal] = "the log has no " + " or ".join(f"{n}.{c}" for n, c in places)

    choose("theta", [("ATT", "Pitch")])
    choose("theta_r", [("ATT", "DesPitch")])
    choose("q", [("RATE", "P"), ("IMU", "GyrY")])
    if identity.autopilot == "ArduPlane":
        ch = _elevator_channel(params)
        if ch is None:
            missing["delta"] = "no SERVOn_FUNCTION is 19 (elevator) in the log's PARM"
        else:
            choose("delta", [("RCOU", f"C{ch}")])
    else:
        choose("delta", [("RATE", "POut")])
    return found, missing


def _sources(index: DataFlashIndex, with_fields: bool) -> tuple[SourceInfo, ...]:
    out = []
    for name, count in sorted(index.counts().items()):
        cols = index.columns_of(name)
        rate = None
        fields = None
        if "TimeUS" in cols:
            rec = index.records(name, None if with_fields else ["TimeUS"])
            if rec is not None:
                rate = rate_hz(_times(rec))
                if with_fields:
                    fl = []
                    for c in cols:
                        v = rec.columns.get(c)
                        if c == "TimeUS" or v is None or isinstance(v, list) or not len(v):
                            continue
                        unit = rec.units.get(c, "")
                        fl.append(FieldInfo(f"{name}:{c}", unit or "number", float(v[0])))
                    fields = tuple(fl)
        out.append(SourceInfo(name, "DataFlash record", count, rate, fields))
    return tuple(out)


def _user_types(config: LogConfig | ConfigTable | None) -> set[str]:
    if isinstance(config, LogConfig):
        return {spec.topic for spec in config.signals.mapped().values()}
    return set()


def _lies(path: Path, index: DataFlashIndex) -> str:
    """ "; the FMT of X gives N bytes where its format makes M" for the FMT records that lie
    about their length ("" for none); a LogError when one of them is a record auvid reads
    (FMT itself, the units, the signals, the timeline): no salvage can read it."""
    lies = index.lying_formats()
    needed = sorted(set(lies) & {"FMT", "FMTU", "UNIT", "MULT", *SIGNAL_TYPES, *TIMELINE_TYPES})
    if needed:
        name = needed[0]
        given, made = lies[name]
        raise LogError(
            f"{path}: not a usable DataFlash log: its FMT record of {name} gives {given} bytes "
            f"where {name}'s format makes {made}; the format records are damaged, so its "
            f"{name} records cannot be found (--salvage cannot read them either)"
        )
    return "".join(
        f"; the FMT of {n} gives {g} bytes where its format makes {m}"
        for n, (g, m) in list(lies.items())[:3]
    )


def read_dataflash(
    path: Path, config: LogConfig | ConfigTable | None, salvage: bool, partial: bool
) -> ReadResult:
    """Read a DataFlash log (module docstring); ``config`` None: the log's own config."""
    index = open_index(path)
    if not index.whole_end:
        raise LogError(f"{path}: not a readable DataFlash log (no whole record in it)")
    lies = _lies(path, index)
    notes: list[str] = []
    if index.skipped:
        if not salvage:
            raise corrupt_refusal(
                path, "DataFlash", f"{index.skipped} bytes inside it belong to no record{lies}"
            )
        notes.append(
            f"corrupt DataFlash log: skipped {index.skipped} bytes that belong to no record "
            f"(--salvage){lies}"
        )
    tail = index.size - index.whole_end
    if tail >= index.longest_record:  # more than a record cut off mid-write: not the end
        what = (
            f"its records stop at byte {index.whole_end} of {index.size}: the "
            f"{tail} bytes after it ({percent(tail, index.size)}) hold no record it defines{lies}"
        )
        if not salvage:
            raise corrupt_refusal(path, "DataFlash", what)
        notes.append(f"corrupt DataFlash log: {what}; read up to there (--salvage)")
    elif tail:
        notes.append(truncation_note("DataFlash", index.whole_end, index.size))
    try:
        return _read(path, index, config, partial, notes)
    except (LogError, KeyError, ValueError, TypeError, IndexError) as e:
        if isinstance(e, LogError):
            raise
        raise LogError(
            f"{path}: not a usable DataFlash log ({type(e).__name__}: {e})"[:300]
        ) from None


def _read(
    path: Path,
    index: DataFlashIndex,
    config: LogConfig | ConfigTable | None,
    partial: bool,
    notes: list[str],
) -> ReadResult:
    t0 = _t0(index)
    params = _parameters(index, t0)
    identity = _identity(index, params.initial)
    timeline = _timeline(path, index, identity, t0)
    found, missing = _found(index, identity, params.initial)
    zero = zero_config(path.name, identity, params, found, timeline, missing)
    cfg, used, choices = resolve_config(path, zero, config, partial)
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
            lambda s, spec: _signal(path, index, s, spec, t0, found, missing),
            lambda: not_flown(path, cfg, identity, params, timeline),
        )
    raw = RawLog(
        str(path),
        "dataflash",
        signals,
        _sources(index, partial),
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
    index: DataFlashIndex,
    s: str,
    spec: Any,
    t0: float,
    found: dict[str, SignalChoice],
    missing: dict[str, str],
) -> RawSignal:
    where = f"{path}: [signals] {s} = {spec.source!r}"
    name, col = spec.topic, spec.field_path
    if spec.transform is not None:
        raise LogError(f"{where}: transform {spec.transform!r} does not apply to DataFlash columns")
    if not index.count(name):
        why = missing.get(s) if s in missing else f"the log has no {name} record"
        raise LogError(f"{path}: {why}")
    cols = index.columns_of(name)
    if col not in cols:
        raise LogError(f"{where}: {name} has no column {col!r}; it has: {', '.join(cols)}")
    want = ["TimeUS", col] + (["I"] if "I" in cols and col != "I" else [])
    rec = index.records(name, want)
    assert rec is not None
    t = _times(rec) - t0
    v = np.asarray(rec[col], dtype=np.float64)
    if "I" in rec.columns:  # several instances (IMU): the first
        first = np.asarray(rec["I"]) == np.min(rec["I"])
        t, v = t[first], v[first]
    unit = rec.units.get(col, "")
    if s in found and found[s].source == spec.source:
        unit = found[s].unit
    return signal_from_arrays(s, spec, t, v, unit)
