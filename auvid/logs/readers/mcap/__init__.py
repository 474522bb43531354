"""MCAP logs (ROS 2 CDR, JSON and protobuf messages): the reader, claimed by the magic bytes.

This module is what the registry imports to ask for a claim, so it holds only that; the
work is one module per job, imported when a file is read:

- :mod:`~auvid.logs.readers.mcap.read`: config, scan, signals and topics -> RawLog;
- :mod:`~auvid.logs.readers.mcap.scan`: the linear scan of the records, bounded against
  damage and decompression bombs;
- :mod:`~auvid.logs.readers.mcap.decode`: message decoding by channel encoding;
- :mod:`~auvid.logs.readers.mcap.embedded`: the config and schemas the file embeds;
- :mod:`~auvid.logs.readers.mcap.signals`: a signal's values and times from the messages;
- :mod:`~auvid.logs.readers.mcap.cdrfast`: the numpy fast path for ROS 2 fields.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from auvid.logs.readers.base import Claim, Probe, Reader, ReadResult

if TYPE_CHECKING:
    from auvid.config import LogConfig

__all__ = ["READER", "McapReader", "MAGIC"]

MAGIC = b"\x89MCAP"


class McapReader(Reader):
    """MCAP files: ROS 2 (CDR with ``ros2msg`` schemas), JSON and protobuf messages."""

    name = "mcap"
    title = "MCAP"
    suffixes = (".mcap",)
    signature = "an MCAP file starts with the magic bytes \\x89MCAP"
    needs_config = False  # the file may embed its config
    maps = "topics"

    def claim(self, probe: Probe) -> Claim:
        return Claim.MAGIC if probe.head.startswith(MAGIC) else Claim.NO

    def read(
        self, path: Path, config: LogConfig | None, *, salvage: bool, partial: bool
    ) -> ReadResult:
        from auvid.logs.readers.mcap.read import read_mcap

        return read_mcap(path, config, salvage, partial)


READER = McapReader()
