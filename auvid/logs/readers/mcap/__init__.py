"""MCAP logs (ROS 2 CDR, JSON and protobuf messages), one module per job:

- :mod:`~auvid.logs.readers.mcap.reader`: the reader (claim by magic bytes, read);
- :mod:`~auvid.logs.readers.mcap.scan`: the linear scan of the records, bounded against
  damage and decompression bombs;
- :mod:`~auvid.logs.readers.mcap.decode`: message decoding by channel encoding;
- :mod:`~auvid.logs.readers.mcap.embedded`: the config and schemas the file embeds;
- :mod:`~auvid.logs.readers.mcap.signals`: a signal's values and times from the messages;
- :mod:`~auvid.logs.readers.mcap.cdrfast`: the numpy fast path for ROS 2 fields.
"""

from __future__ import annotations

from auvid.logs.readers.mcap.embedded import CHECKSUM_KEY, METADATA_NAME, config_checksum
from auvid.logs.readers.mcap.reader import READER, McapReader, read_mcap
from auvid.logs.readers.mcap.scan import MAX_RATIO, McapScan, scan_mcap

__all__ = [
    "READER",
    "McapReader",
    "read_mcap",
    "scan_mcap",
    "McapScan",
    "METADATA_NAME",
    "CHECKSUM_KEY",
    "config_checksum",
    "MAX_RATIO",
]
