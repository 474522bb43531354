"""What an autopilot's log says of itself, beyond the signals: its parameters (as set at the
start and as changed in flight), who wrote it (autopilot, firmware, vehicle type) and when
the vehicle was armed and in which mode.

Readers of autopilot logs (ULog, DataFlash, MAVLink telemetry) fill these into
:class:`~auvid.logs.rawlog.RawLog`; :mod:`auvid.logs.flying` turns the timeline into the
spans where the pitch loop flies. Every time is in seconds on the RawLog's own time base
(the stamps of its signals), so that spans and signals line up.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "ParameterChange",
    "LogParameters",
    "AutopilotIdentity",
    "ArmingChange",
    "ModeChange",
    "Timeline",
    "MAX_CHANGES",
    "check_changes",
]

# arming or mode changes one log may hold: a change a minute for a week. A log with more is
# damaged or made up (a mode flipped in every HEARTBEAT), and listing its timeline would
# take longer than reading it
MAX_CHANGES = 10_000


def check_changes(path: object, arming: int, modes: int, source: str) -> None:
    """Refuse a log whose timeline (``source``) holds more than :data:`MAX_CHANGES` arming
    or mode changes, counted before they are built (:class:`~auvid.errors.LogError`)."""
    from auvid.errors import LogError

    for what, n in (("arming", arming), ("mode", modes)):
        if n > MAX_CHANGES:
            raise LogError(
                f"{path}: {n:,} {what} changes in its {source}, more than the {MAX_CHANGES:,} "
                "a log of real flights holds: the log is damaged; give auvid the flight to "
                "fit as a CSV or MCAP of theta, q, delta and theta_r instead"
            )


@dataclass(frozen=True)
class ParameterChange:
    """A parameter set to ``value`` at ``t_s`` (s, on the log's time base) in flight."""

    name: str
    value: float
    t_s: float

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "value": self.value, "t_s": self.t_s}


@dataclass(frozen=True)
class LogParameters:
    """The parameters a log holds: ``initial`` (as set when logging started) and the
    ``changes`` made after that, in time order. ``source`` names the records they came from
    (``"ULog parameters"``, ``"PARM"``, ``"PARAM_VALUE"``)."""

    initial: dict[str, float]
    changes: tuple[ParameterChange, ...] = ()
    source: str = ""
    #: parameters the log sets to a value that is not a finite number (NaN, inf), with the
    #: time it was set (a start value at the log's start): kept out of ``initial`` and
    #: ``changes``, so that a law that flies one is refused naming it, not found "missing"
    nonfinite: tuple[ParameterChange, ...] = ()

    def nonfinite_at(
        self, names: tuple[str, ...] | list[str], t_s: float
    ) -> ParameterChange | None:
        """The first of ``names`` whose setting in force at ``t_s`` is not a finite number
        (set so and not set again to a number since), or None."""
        for bad in self.nonfinite:
            if bad.name not in names or bad.t_s > t_s:
                continue
            if not any(c.name == bad.name and bad.t_s < c.t_s <= t_s for c in self.changes):
                return bad
        return None

    def at(self, t_s: float) -> dict[str, float]:
        """The parameter set in force at ``t_s``."""
        out = dict(self.initial)
        for c in self.changes:
            if c.t_s > t_s:
                break
            out[c.name] = c.value
        return out

    def final(self) -> dict[str, float]:
        """The parameter set in force at the end of the log."""
        return self.at(float("inf"))

    def changes_of(self, names: set[str] | frozenset[str]) -> tuple[ParameterChange, ...]:
        """The changes of these parameters that changed a value (a re-send of the same value
        is not a change)."""
        now = dict(self.initial)
        out = []
        for c in self.changes:
            if c.name in names and now.get(c.name) != c.value:
                out.append(c)
            now[c.name] = c.value
        return tuple(out)

    def sha256(self, names: list[str] | None = None) -> str:
        """A digest of the initial values (of ``names``, or all), as a params file's is."""
        keys = sorted(self.initial) if names is None else sorted(names)
        text = "".join(f"{k},{self.initial[k]!r}\n" for k in keys if k in self.initial)
        return hashlib.sha256(text.encode()).hexdigest()

    def to_dict(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "count": len(self.initial),
            "initial": dict(self.initial),
            "changes": [c.to_dict() for c in self.changes],
        }


@dataclass(frozen=True)
class AutopilotIdentity:
    """Who wrote the log: ``autopilot`` ("PX4", "ArduSub", "ArduPlane", "ArduCopter",
    "ArduRover", or "ArduPilot" when the vehicle is not told), the ``firmware`` version
    as the log states it, the vehicle type in words and its MAVLink ``mav_type``; ``sources``
    says which message or parameter gave each."""

    autopilot: str
    firmware: str | None = None
    vehicle_type: str | None = None
    mav_type: int | None = None
    sources: dict[str, str] = field(default_factory=dict)

    @property
    def is_px4(self) -> bool:
        return self.autopilot == "PX4"

    @property
    def is_ardupilot(self) -> bool:
        return self.autopilot.startswith("Ardu")

    def to_dict(self) -> dict[str, Any]:
        return {
            "autopilot": self.autopilot,
            "firmware": self.firmware,
            "vehicle_type": self.vehicle_type,
            "mav_type": self.mav_type,
            "sources": dict(self.sources),
        }

    def about(self) -> dict[str, str]:
        """As :attr:`RawLog.about` lists it (words only)."""
        out = {"autopilot": self.autopilot}
        if self.firmware:
            out["firmware"] = self.firmware
        if self.vehicle_type:
            out["vehicle_type"] = self.vehicle_type
        return out


@dataclass(frozen=True)
class ArmingChange:
    """The vehicle armed (``armed``) or disarmed at ``t_s``."""

    t_s: float
    armed: bool

    def to_dict(self) -> dict[str, Any]:
        return {"t_s": self.t_s, "armed": self.armed}


@dataclass(frozen=True)
class ModeChange:
    """The mode became ``mode`` (its name) at ``t_s``; ``number`` is the autopilot's own
    (ArduPilot's mode number, PX4's nav_state). ``attitude`` is what the log itself says of
    the attitude loop in this mode where it says it (PX4's vehicle_control_mode), else None
    (then the mode table of :mod:`auvid.logs.flying` decides)."""

    t_s: float
    mode: str
    number: int
    attitude: bool | None = None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"t_s": self.t_s, "mode": self.mode, "number": self.number}
        if self.attitude is not None:
            out["attitude"] = self.attitude
        return out


@dataclass(frozen=True)
class Timeline:
    """When the vehicle was armed and in which mode: each list in time order, the state at
    the log's start as its first entry where the log says it. ``start_s`` and ``end_s`` are
    the log's first and last times; ``arming_source`` and ``mode_source`` name the messages
    (``"vehicle_status.arming_state"``, ``"ARM"``, ``"HEARTBEAT.base_mode"``)."""

    arming: tuple[ArmingChange, ...]
    modes: tuple[ModeChange, ...]
    start_s: float
    end_s: float
    arming_source: str = ""
    mode_source: str = ""

    @property
    def ever_armed(self) -> bool:
        return any(a.armed for a in self.arming)

    def to_dict(self) -> dict[str, Any]:
        return {
            "start_s": self.start_s,
            "end_s": self.end_s,
            "arming_source": self.arming_source,
            "mode_source": self.mode_source,
            "arming": [a.to_dict() for a in self.arming],
            "modes": [m.to_dict() for m in self.modes],
        }
