"""ROS 2 bag folders: the reader, claimed by the folder's metadata.yaml beside its storage
files (sqlite3 ``.db3`` or ``.mcap``). A folder given as the log is read as a bag.

Messages are decoded by rosbags from the bag's own message definitions where it holds them
(custom types included), else from the standard ROS 2 types; ``[signals]`` maps them as for
MCAP, ``topic:field.path``. The work is :mod:`~auvid.logs.readers.bagread`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from auvid.logs.readers.base import Claim, Probe, Reader, ReadResult

if TYPE_CHECKING:
    from auvid.config import LogConfig

__all__ = ["READER", "Rosbag2Reader"]


class Rosbag2Reader(Reader):
    """ROS 2 bag folders (sqlite3 or MCAP storage), read by rosbags."""

    name = "rosbag2"
    title = "ROS 2 bag"
    signature = "a ROS 2 bag is a folder with metadata.yaml and .db3 or .mcap files"
    folders = True
    maps = "topics"

    def claim(self, probe: Probe) -> Claim:
        names = set(probe.names)
        if "metadata.yaml" in names and any(n.endswith((".db3", ".mcap")) for n in names):
            return Claim.MAGIC
        return Claim.NO

    def read(
        self, path: Path, config: LogConfig | None, *, salvage: bool, partial: bool
    ) -> ReadResult:
        from auvid.logs.readers.bagread import read_bag

        return read_bag(path, config, salvage, partial, self.name)


READER = Rosbag2Reader()
