"""A log as a reader returns it: each signal with its own stamps, and what the file holds.

This is the record every reader (:mod:`auvid.logs.readers`) produces and conditioning
(:mod:`auvid.logs.grid`) consumes; nothing in it is on a common grid yet.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from auvid.logs.autopilot import AutopilotIdentity, LogParameters, Timeline
    from auvid.logs.listing import FieldInfo

__all__ = ["RawSignal", "RawLog", "SourceInfo"]

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class RawSignal:
    """One signal as read: its own time stamps (s) and values (config units, scaled).

    ``unit`` is the unit the log itself gave the field (a DataFlash FMTU unit, ``"rad"`` for
    a ULog quaternion's pitch, ``"normalised"`` for an autopilot's command); empty where
    the format does not say."""

    name: str
    source: str
    t: Array
    values: Array
    unit: str = ""

    @property
    def rate_hz(self) -> float | None:
        """The mean rate of the stamps (None with fewer than two)."""
        n = self.t.size
        if n < 2 or not self.t[-1] > self.t[0]:
            return None
        return float((n - 1) / (self.t[-1] - self.t[0]))


@dataclass(frozen=True)
class SourceInfo:
    """A topic or column of the file: name, type, message count and rate; for inspection,
    the numeric fields in it (:mod:`auvid.logs.listing`), and whether that list was cut."""

    name: str
    type: str
    count: int
    rate_hz: float | None
    fields: tuple[FieldInfo, ...] | None = None
    fields_cut: bool = False

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "type": self.type,
            "count": self.count,
            "rate_hz": self.rate_hz,
        }
        if self.fields is not None:
            out["fields"] = [f.to_dict() for f in self.fields]
            if self.fields_cut:
                out["fields_cut"] = True
        return out


@dataclass(frozen=True)
class RawLog:
    """Everything a reader found: the signals (those present) and what the file holds.

    ``format`` is the reader's name (``"mcap"``, ``"csv"``). ``sources`` lists every topic
    or column; read for inspection (``partial``), each with its numeric fields. ``notes``
    say what the reader had to do (the intact part of a damaged file). ``missing`` names the
    signals a partial read could not give, and why. ``stamps_in_seconds``: the reader made
    the stamps seconds itself (a log time, a message header's stamp); False when they are a
    column or field as logged, which may count other units (conditioning then says which
    scale would make them seconds). ``about`` is what the file says of itself, for
    inspection (the profile and library that wrote an MCAP file; an autopilot's name,
    firmware and vehicle type).

    Autopilot logs also give, where the format holds them: ``parameters`` (as set at the
    start and as changed in flight), ``autopilot`` (who wrote the log) and ``timeline``
    (arming and mode changes), on the signals' time base; ``config_choices`` says where
    each key of a config the reader chose itself came from (``"signals.theta"`` ->
    ``"vehicle_attitude.q"``). All are None or empty for formats that hold none (MCAP, CSV).

    ``embedded_config`` is the config the file gives itself, as the tables of a config file:
    an MCAP file's ``auvid`` metadata record, or the one an autopilot's reader chose from the
    log's messages and parameters (before a user's config is merged over it); None without.
    """

    path: str
    format: str
    signals: dict[str, RawSignal]
    sources: tuple[SourceInfo, ...]
    notes: tuple[str, ...] = ()
    embedded_config: dict[str, Any] | None = None
    missing: dict[str, str] = field(default_factory=dict)  # signal -> why (partial reads)
    stamps_in_seconds: bool = False
    about: dict[str, str] = field(default_factory=dict)
    parameters: LogParameters | None = None
    autopilot: AutopilotIdentity | None = None
    timeline: Timeline | None = None
    config_choices: dict[str, str] = field(default_factory=dict)

    def autopilot_dict(self) -> dict[str, Any]:
        """The autopilot part for a report: identity, parameter count and changes, timeline
        and the chosen config's sources (empty for a log without them)."""
        out: dict[str, Any] = {}
        if self.autopilot is not None:
            out["identity"] = self.autopilot.to_dict()
        if self.parameters is not None:
            p = self.parameters.to_dict()
            p.pop("initial")
            out["parameters"] = p
        if self.timeline is not None:
            out["timeline"] = self.timeline.to_dict()
        if self.config_choices:
            out["config_choices"] = dict(self.config_choices)
        return out
