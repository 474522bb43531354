"""PX4 ULog files (.ulg): the reader, claimed by the magic bytes ``ULog\\x01\\x12\\x35``.

This module is what the registry imports to ask for a claim; the reading (pyulog, with its
message filter) is :mod:`~auvid.logs.readers.ulog.read`, imported when a file is read.

A ULog gives its own config (:mod:`~auvid.logs.readers.zeroconfig`): theta from
vehicle_attitude.q (w, x, y, z; FRD body, nose up positive), q from
vehicle_angular_velocity.xyz[1] (older logs: vehicle_attitude.pitchspeed), theta_r from
vehicle_attitude_setpoint.q_d (older: pitch_body), the command from
vehicle_torque_setpoint.xyz[1] (older: actuator_controls_0.control[1]), arming and mode from
vehicle_status, and the law from the log's parameters. A ``--config`` is merged over it key
by key (:mod:`auvid.config.merge`), with ``[signals]`` sources as ``message:field``
(``vehicle_attitude:q``, ``vehicle_angular_velocity:xyz[1]``).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from auvid.logs.readers.base import Claim, Probe, Reader, ReadResult

if TYPE_CHECKING:
    from auvid.config import LogConfig

__all__ = ["READER", "ULogReader", "MAGIC"]

MAGIC = b"ULog\x01\x12\x35"


class ULogReader(Reader):
    """PX4 ULog files, read by pyulog."""

    name = "ulog"
    title = "PX4 ULog"
    suffixes = (".ulg",)
    signature = "a ULog file starts with the magic bytes ULog\\x01\\x12\\x35"
    needs_config = False  # the log's own messages and parameters give it
    merges_config = True
    maps = "messages"

    def claim(self, probe: Probe) -> Claim:
        return Claim.MAGIC if probe.head.startswith(MAGIC) else Claim.NO

    def read(
        self, path: Path, config: LogConfig | None, *, salvage: bool, partial: bool
    ) -> ReadResult:
        from auvid.logs.readers.ulog.read import read_ulog

        return read_ulog(path, config, salvage, partial)


READER = ULogReader()
