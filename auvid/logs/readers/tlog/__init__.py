"""MAVLink telemetry logs (.tlog, what QGroundControl and Mission Planner record): the
reader, claimed by the structure of the file's first records (an 8-byte big-endian time in
microseconds since 1970, then a MAVLink 1 or 2 packet, ``\\xfe`` or ``\\xfd``).

This module is what the registry imports to ask for a claim; the reading is
:mod:`~auvid.logs.readers.tlog.read`, over the packets framed and decoded with numpy by
:mod:`~auvid.logs.readers.tlog.packets` (pymavlink's ardupilotmega dialect gives the message
layouts; its parser is not used).

theta and q from ATTITUDE (pitch, pitchspeed), theta_r from NAV_CONTROLLER_OUTPUT.nav_pitch
or ATTITUDE_TARGET.q, the command from SERVO_OUTPUT_RAW (the servo whose SERVOn_FUNCTION is
19, elevator); arming and mode from the vehicle's HEARTBEAT, parameters from PARAM_VALUE.
Telemetry is slow (often 4-10 Hz): the sources list the rate found.
"""

from __future__ import annotations

import struct
import time
from pathlib import Path
from typing import TYPE_CHECKING

from auvid.logs.readers.base import Claim, Probe, Reader, ReadResult

if TYPE_CHECKING:
    from auvid.config import LogConfig

__all__ = ["READER", "TlogReader", "looks_like_tlog"]

# 1970 (a ground station whose clock was never set) up to 20 years from now
_EPOCH_US = (0, int((time.time() + 20 * 365 * 86400) * 1e6))


def looks_like_tlog(head: bytes, records: int = 3) -> bool:
    """Whether ``head`` starts with ``records`` telemetry records: a time, then a MAVLink
    packet whose length leads to the next record; every time plausible but one (a damaged
    stamp, which the reader skips), and never the only one."""
    at = 0
    seen = implausible = 0
    while seen < records and at + 10 <= len(head):
        (t_us,) = struct.unpack(">Q", head[at : at + 8])
        implausible += not _EPOCH_US[0] <= t_us <= _EPOCH_US[1]
        if implausible > 1:
            return False
        magic, length = head[at + 8], head[at + 9]
        if magic == 0xFE:
            size = 8 + 8 + length
        elif magic == 0xFD:
            if at + 11 > len(head):
                break
            signed = head[at + 10] & 0x01
            size = 8 + 12 + length + (13 if signed else 0)
        else:
            return False
        at += size
        seen += 1
    return seen > implausible and (seen >= records or at >= len(head) - 10)


class TlogReader(Reader):
    """MAVLink telemetry logs, decoded with numpy by the layouts of pymavlink's dialect."""

    name = "tlog"
    title = "MAVLink telemetry"
    suffixes = (".tlog",)
    signature = (
        "a .tlog is records of an 8-byte time (us since 1970) and a MAVLink packet (\\xfe or \\xfd)"
    )
    needs_config = False
    merges_config = True
    maps = "messages"

    def claim(self, probe: Probe) -> Claim:
        try:
            return Claim.STRUCTURE if looks_like_tlog(probe.head) else Claim.NO
        except Exception:  # a claim never raises
            return Claim.NO

    def read(
        self, path: Path, config: LogConfig | None, *, salvage: bool, partial: bool
    ) -> ReadResult:
        from auvid.logs.readers.tlog.read import read_tlog

        return read_tlog(path, config, salvage, partial)


READER = TlogReader()
