"""ROS 1 bags (.bag): the reader, claimed by the magic bytes ``#ROSBAG V2.0``.

Messages are decoded by rosbags from the bag's own message definitions (custom types
included); ``[signals]`` maps them as for MCAP, ``topic:field.path``. The work is
:mod:`~auvid.logs.readers.bagread`, imported when a bag is read.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from auvid.logs.readers.base import Claim, Probe, Reader, ReadResult

if TYPE_CHECKING:
    from auvid.config import LogConfig

__all__ = ["READER", "Rosbag1Reader", "MAGIC"]

MAGIC = b"#ROSBAG V2.0\n"


class Rosbag1Reader(Reader):
    """ROS 1 bags, read by rosbags."""

    name = "rosbag1"
    title = "ROS 1 bag"
    suffixes = (".bag",)
    signature = "a ROS 1 bag starts with #ROSBAG V2.0"
    maps = "topics"

    def claim(self, probe: Probe) -> Claim:
        return Claim.MAGIC if probe.head.startswith(MAGIC) else Claim.NO

    def read(
        self, path: Path, config: LogConfig | None, *, salvage: bool, partial: bool
    ) -> ReadResult:
        from auvid.logs.readers.bagread import read_bag

        return read_bag(path, config, salvage, partial, self.name)


READER = Rosbag1Reader()
