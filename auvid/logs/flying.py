"""The time when the pitch loop flies: armed, in a mode where the autopilot closes its
attitude loop, split wherever the law's parameters change in flight.

:func:`flying_spans` turns a :class:`~auvid.logs.rawlog.RawLog`'s timeline (arming and mode
changes, :mod:`auvid.logs.autopilot`) into ``flying: [{start_s, end_s, mode}]``, in seconds
from the log's first sample (as ``window_s``), or says why there is none.

The mode tables, one per autopilot, come from the autopilots' sources: a mode is in when
the code that runs it feeds the attitude controller an angle target (so theta_r is the
setpoint and the angle loop is closed), out when it passes the pilot's sticks to the
motors or closes only the rate loop.

**ArduSub** (``ArduSub/mode.h`` for the numbers; each ``ArduSub/mode_*.cpp``'s ``run()``):

===  ============  ===  ================================================================
 0   STABILIZE     in   input_euler_angle_roll_pitch_euler_rate_yaw
 1   ACRO          out  input_rate_bf_roll_pitch_yaw: the rate loop only
 2   ALT_HOLD      in   as STABILIZE, with the depth controller
 3   AUTO          in   the waypoint controller feeds the angle targets
 4   GUIDED        in   as AUTO
 7   CIRCLE        in   input_euler_angle_roll_pitch_(euler_rate_)yaw
 9   SURFACE       in   input_euler_angle_roll_pitch_euler_rate_yaw (with a depth sensor)
16   POSHOLD       in   as ALT_HOLD, with the position controller
19   MANUAL        out  motors.set_pitch(stick): no stabilisation
20   MOTOR_DETECT  out  a motor test, not a controller
21   SURFTRAK      in   ALT_HOLD holding range to the bottom
===  ============  ===  ================================================================

**ArduCopter** (``ArduCopter/mode.h``): in are STABILIZE 0, ALT_HOLD 2, AUTO 3, GUIDED 4,
LOITER 5, RTL 6, CIRCLE 7, LAND 9, DRIFT 11, SPORT 13 (input_euler_rate: the angle loop
tracks the integrated target), POSHOLD 16, BRAKE 17, AVOID_ADSB 19, GUIDED_NOGPS 20,
SMART_RTL 21, FLOWHOLD 22, FOLLOW 23, ZIGZAG 24, AUTO_RTL 27; out are ACRO 1 (rate loop),
FLIP 14, AUTOTUNE 15 and SYSTEMID 25 (they inject their own inputs), THROW 18, AUTOROTATE
26, TURTLE 28.

**ArduPlane** (``ArduPlane/mode.h``; the pitch loop is AP_PitchController fed nav_pitch_cd):
in are CIRCLE 1, STABILIZE 2, FLY_BY_WIRE_A 5, FLY_BY_WIRE_B 6, CRUISE 7, AUTO 10, RTL 11,
LOITER 12, TAKEOFF 13, AVOID_ADSB 14, GUIDED 15, THERMAL 24; out are MANUAL 0, TRAINING 3
(the pilot's pitch within limits), ACRO 4 (rate), AUTOTUNE 8 and the quadplane's Q modes
17-23, 25 (the multicopter controller flies them).

**PX4** (``src/modules/commander/ModeUtil/control_mode.cpp``, getVehicleControlMode: the
nav_states that set flag_control_attitude_enabled), by vehicle:

- multicopter (a rotary-wing MAV_TYPE: 2, 3, 4, 13, 14, 15, 29, 35): MANUAL 0 is stabilised there,
  so in are MANUAL 0, ALTCTL 1, POSCTL 2, AUTO_MISSION 3, AUTO_LOITER 4, AUTO_RTL 5,
  DESCEND 12, STAB 15, AUTO_TAKEOFF 17, AUTO_LAND 18, AUTO_FOLLOW_TARGET 19,
  AUTO_PRECLAND 20, ORBIT 21, AUTO_VTOL_TAKEOFF 22; out are ACRO 10 (rates only) and
  TERMINATION 13;
- fixed wing and others: as the multicopter but MANUAL 0 is out (direct);
- UUV (MAV_TYPE 12): ``src/modules/uuv_att_control/uuv_att_control.cpp`` runs its attitude
  PD only when the mode is not manual (``!flag_control_manual_enabled``), so MANUAL,
  ALTCTL, POSCTL, STAB and ACRO are out and the automatic modes in.

OFFBOARD 14 closes the attitude loop unless offboard_control_mode asks for body rates
only: it is in where the log's vehicle_control_mode.flag_control_attitude_enabled says so
(:attr:`ModeChange.attitude`), out otherwise. Modes not in a table are out (and named).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from auvid.logs.autopilot import AutopilotIdentity, ModeChange, Timeline
from auvid.logs.rawlog import RawLog

if TYPE_CHECKING:
    from auvid.control import Law

__all__ = [
    "FlyingSpan",
    "Flying",
    "flying_spans",
    "law_parameter_names",
    "NEEDS",
    "mode_table",
    "ARDUSUB_MODES",
    "ARDUCOPTER_MODES",
    "ARDUPLANE_MODES",
    "PX4_NAV_STATES",
    "MIN_SPAN_S",
]

# mode number -> (name, attitude loop closed)
ARDUSUB_MODES: dict[int, tuple[str, bool]] = {
    0: ("STABILIZE", True),
    1: ("ACRO", False),
    2: ("ALT_HOLD", True),
    3: ("AUTO", True),
    4: ("GUIDED", True),
    7: ("CIRCLE", True),
    9: ("SURFACE", True),
    16: ("POSHOLD", True),
    19: ("MANUAL", False),
    20: ("MOTOR_DETECT", False),
    21: ("SURFTRAK", True),
}
ARDUCOPTER_MODES: dict[int, tuple[str, bool]] = {
    0: ("STABILIZE", True),
    1: ("ACRO", False),
    2: ("ALT_HOLD", True),
    3: ("AUTO", True),
    4: ("GUIDED", True),
    5: ("LOITER", True),
    6: ("RTL", True),
    7: ("CIRCLE", True),
    9: ("LAND", True),
    11: ("DRIFT", True),
    13: ("SPORT", True),
    14: ("FLIP", False),
    15: ("AUTOTUNE", False),
    16: ("POSHOLD", True),
    17: ("BRAKE", True),
    18: ("THROW", False),
    19: ("AVOID_ADSB", True),
    20: ("GUIDED_NOGPS", True),
    21: ("SMART_RTL", True),
    22: ("FLOWHOLD", True),
    23: ("FOLLOW", True),
    24: ("ZIGZAG", True),
    25: ("SYSTEMID", False),
    26: ("AUTOROTATE", False),
    27: ("AUTO_RTL", True),
    28: ("TURTLE", False),
}
ARDUPLANE_MODES: dict[int, tuple[str, bool]] = {
    0: ("MANUAL", False),
    1: ("CIRCLE", True),
    2: ("STABILIZE", True),
    3: ("TRAINING", False),
    4: ("ACRO", False),
    5: ("FLY_BY_WIRE_A", True),
    6: ("FLY_BY_WIRE_B", True),
    7: ("CRUISE", True),
    8: ("AUTOTUNE", False),
    10: ("AUTO", True),
    11: ("RTL", True),
    12: ("LOITER", True),
    13: ("TAKEOFF", True),
    14: ("AVOID_ADSB", True),
    15: ("GUIDED", True),
    17: ("QSTABILIZE", False),
    18: ("QHOVER", False),
    19: ("QLOITER", False),
    20: ("QLAND", False),
    21: ("QRTL", False),
    22: ("QAUTOTUNE", False),
    23: ("QACRO", False),
    24: ("THERMAL", True),
    25: ("LOITER_ALT_QLAND", False),
}
# nav_state -> name; which are in depends on the vehicle (_px4_closed)
PX4_NAV_STATES: dict[int, str] = {
    0: "MANUAL",
    1: "ALTCTL",
    2: "POSCTL",
    3: "AUTO_MISSION",
    4: "AUTO_LOITER",
    5: "AUTO_RTL",
    10: "ACRO",
    12: "DESCEND",
    13: "TERMINATION",
    14: "OFFBOARD",
    15: "STAB",
    17: "AUTO_TAKEOFF",
    18: "AUTO_LAND",
    19: "AUTO_FOLLOW_TARGET",
    20: "AUTO_PRECLAND",
    21: "ORBIT",
    22: "AUTO_VTOL_TAKEOFF",
}
_PX4_AUTO = {3, 4, 5, 12, 17, 18, 19, 20, 21, 22}
_PX4_MANUAL_STABILISED = {1, 2, 15}
MAV_TYPE_SUBMARINE = 12
# MAV_TYPE of the rotary wings (PX4's VEHICLE_TYPE_ROTARY_WING): quad, coaxial, heli, hexa,
# octo, tricopter, dodeca, decarotor
MULTICOPTER_MAV_TYPES = frozenset({2, 3, 4, 13, 14, 15, 29, 35})
MIN_SPAN_S = 1.0  # a flying span shorter than this holds nothing to fit


def px4_mode_name(nav_state: int) -> str:
    return PX4_NAV_STATES.get(nav_state, f"nav_state {nav_state}")


def mode_table(identity: AutopilotIdentity | None) -> dict[int, tuple[str, bool]] | None:
    """The table of ``identity``'s autopilot: mode number -> (name, attitude loop closed);
    None for an autopilot auvid has no table for."""
    if identity is None:
        return None
    if identity.autopilot == "PX4":
        sub = identity.mav_type == MAV_TYPE_SUBMARINE
        mc = identity.mav_type in MULTICOPTER_MAV_TYPES
        return {n: (name, _px4_closed(n, sub, mc)) for n, name in PX4_NAV_STATES.items()}
    return {
        "ArduSub": ARDUSUB_MODES,
        "ArduCopter": ARDUCOPTER_MODES,
        "ArduPlane": ARDUPLANE_MODES,
    }.get(identity.autopilot)


def _px4_closed(nav_state: int, submarine: bool, multicopter: bool) -> bool:
    if nav_state in _PX4_AUTO:
        return True
    if submarine:  # uuv_att_control flies only the modes that are not manual
        return False
    if nav_state in _PX4_MANUAL_STABILISED:
        return True
    return nav_state == 0 and multicopter


NEEDS = "auvid needs a flight with the pitch loop closed"  # what a refusal asks for


@dataclass(frozen=True)
class FlyingSpan:
    """Armed in ``mode`` with the attitude loop closed, from ``start_s`` to ``end_s`` (s from
    the log's first sample), under one parameter set."""

    start_s: float
    end_s: float
    mode: str

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def to_dict(self) -> dict[str, Any]:
        return {"start_s": self.start_s, "end_s": self.end_s, "mode": self.mode}


@dataclass(frozen=True)
class Flying:
    """The flying spans of a log, and, when there is none, ``why`` in one phrase naming the
    message it was told from (``never armed (vehicle_status.arming_state)``). ``splits``
    are the parameter changes (name, t_s from the first sample) that split a span.
    ``origin_s``: the time the spans count from (the log's first sample) on the log's own
    time base, that of its parameters and timeline. ``told``: whether the log tells when the
    loop flies at all (False: no mode record, or an autopilot without a mode table, so no
    span is known rather than none flown)."""

    spans: tuple[FlyingSpan, ...]
    why: str | None = None
    splits: tuple[tuple[str, float], ...] = ()
    origin_s: float = 0.0
    told: bool = True

    @property
    def total_s(self) -> float:
        return sum(s.duration_s for s in self.spans)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"flying": [s.to_dict() for s in self.spans]}
        if self.why is not None:
            out["not_flying"] = self.why
        if self.splits:
            out["split_at"] = [{"parameter": n, "t_s": t} for n, t in self.splits]
        return out


def law_parameter_names(law: Law) -> tuple[str, ...]:
    """The autopilot parameters ``law`` flies by (a preset's: ``ATC_RAT_PIT_P``, ...), at
    whose in-flight changes the flying time splits; none for a PID or a state space."""
    params = getattr(law, "parameters", None)
    return tuple(params()) if callable(params) else ()


def _first_sample(raw: RawLog, timeline: Timeline) -> float:
    firsts = [float(s.t[0]) for s in raw.signals.values() if s.t.size]
    return min(firsts) if firsts else timeline.start_s


def flying_spans(raw: RawLog, law_parameters: Iterable[str] = ()) -> Flying:
    """The spans of ``raw`` where the pitch loop flies (module docstring), split at each
    in-flight change of one of ``law_parameters`` (the law's own, e.g.
    ``ATC_RAT_PIT_P``). Spans shorter than :data:`MIN_SPAN_S` are left out."""
    tl = raw.timeline
    if tl is None:
        return Flying((), f"the {raw.format} log holds no arming or mode record", told=False)
    table = mode_table(raw.autopilot)
    if table is None:
        who = raw.autopilot.autopilot if raw.autopilot else "this autopilot"
        return Flying(
            (), f"auvid has no table of the modes where {who} closes its pitch loop", told=False
        )
    if not tl.ever_armed:
        return Flying((), f"never armed ({tl.arming_source})")
    t0 = _first_sample(raw, tl)
    # the state changes in time order: (t, kind, value)
    events: list[tuple[float, int, Any]] = [(a.t_s, 0, a.armed) for a in tl.arming]
    events += [(m.t_s, 1, m) for m in tl.modes]
    splits: list[tuple[str, float]] = []
    if raw.parameters is not None:
        for c in raw.parameters.changes_of(frozenset(law_parameters)):
            if tl.start_s < c.t_s < tl.end_s:
                events.append((c.t_s, 2, c.name))
                splits.append((c.name, c.t_s - t0))
    events.sort(key=lambda e: (e[0], e[1]))
    armed = False
    mode: ModeChange | None = None
    spans: list[FlyingSpan] = []
    start: float | None = None
    seen_modes: list[str] = []

    def closed() -> bool:
        if not armed or mode is None:
            return False
        if mode.attitude is not None:
            return mode.attitude
        entry = table.get(mode.number)
        return entry is not None and entry[1]

    short: list[tuple[float, str]] = []  # closed-loop stretches too short to be spans

    def close_at(t: float) -> None:
        nonlocal start
        if start is not None and mode is not None:
            if t - start >= MIN_SPAN_S:
                spans.append(FlyingSpan(start - t0, t - t0, mode.mode))
            else:
                short.append((t - start, mode.mode))
        start = None

    for t, kind, value in events:
        was = closed()
        if kind == 0:
            armed = bool(value)
        elif kind == 1:
            if was:
                close_at(t)
            mode = value
        elif was:  # a parameter of the law changed: a new span under the new law
            close_at(t)
        now = closed()
        if armed and mode is not None and mode.mode not in seen_modes:
            seen_modes.append(mode.mode)
        if was and not now:
            close_at(t)
        if now and start is None:
            start = max(t, tl.start_s)
    if closed():
        close_at(tl.end_s)
    if spans:
        return Flying(tuple(spans), None, tuple(splits), t0)
    if mode is None and not tl.modes:
        return Flying((), f"no mode record in the log ({tl.mode_source or 'none'})", told=False)
    if short:  # the loop flew, but never long enough at a stretch
        longest, in_mode = max(short)
        return Flying(
            (),
            f"the pitch loop flies only in stretches shorter than {MIN_SPAN_S:g} s ({len(short)} "
            f"of them, the longest {longest:.2f} s in {in_mode}; arming and modes from "
            f"{tl.mode_source})",
            tuple(splits),
            t0,
        )
    armed_modes = ", ".join(seen_modes) if seen_modes else "none logged"
    return Flying(
        (),
        f"armed only in modes where the pitch loop is open ({armed_modes}; {tl.mode_source})",
        tuple(splits),
        t0,
    )
