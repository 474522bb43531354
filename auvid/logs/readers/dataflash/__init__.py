"""ArduPilot DataFlash logs (.bin): the reader, claimed by the magic bytes of the first record
(``\\xa3\\x95\\x80``: the FMT record that defines FMT).

This module is what the registry imports to ask for a claim; the work is one module per
job, imported when a file is read:

- :mod:`~auvid.logs.readers.dataflash.records`: the records of the types needed, decoded
  with numpy at the offsets pymavlink's indexer found (DataFlash records are fixed-size,
  declared by FMT), with the units and multipliers of the log's own FMTU, UNIT and MULT;
- :mod:`~auvid.logs.readers.dataflash.read`: parameters (PARM), identity (MSG, VER),
  arming (ARM, else EV) and mode (MODE), the signals and the log's own config.

The log gives its own config (:mod:`~auvid.logs.readers.zeroconfig`): theta and theta_r
from ATT.Pitch and ATT.DesPitch, q from RATE.P (else IMU.GyrY), the command from
RATE.POut; for ArduPlane the elevator from RCOU.Cn where SERVOn_FUNCTION is 19. A
``--config`` is merged over it key by key, with ``[signals]`` sources as ``TYPE:Column``
(``ATT:Pitch``).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from auvid.logs.readers.base import Claim, Probe, Reader, ReadResult

if TYPE_CHECKING:
    from auvid.config import LogConfig

__all__ = ["READER", "DataFlashReader", "MAGIC"]

MAGIC = b"\xa3\x95\x80"


class DataFlashReader(Reader):
    """ArduPilot DataFlash logs, indexed by pymavlink's DFReader."""

    name = "dataflash"
    title = "ArduPilot DataFlash"
    suffixes = (".bin",)
    signature = "a DataFlash log starts with the FMT record's bytes \\xa3\\x95\\x80"
    needs_config = False  # its own records and parameters give it
    merges_config = True
    maps = "messages"

    def claim(self, probe: Probe) -> Claim:
        return Claim.MAGIC if probe.head.startswith(MAGIC) else Claim.NO

    def read(
        self, path: Path, config: LogConfig | None, *, salvage: bool, partial: bool
    ) -> ReadResult:
        from auvid.logs.readers.dataflash.read import read_dataflash

        return read_dataflash(path, config, salvage, partial)


READER = DataFlashReader()
