"""The reader contract: what one format's module gives the registry.

A reader says how strongly a file's content is its format (:meth:`Reader.claim`, on a
:class:`Probe` of the file's first bytes or a folder's names) and reads it into a
:class:`~auvid.logs.rawlog.RawLog` (:meth:`Reader.read`). The registry
(:mod:`auvid.logs.readers`) asks every reader and picks one; the suffix is only a hint.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar, NamedTuple

from auvid.logs.rawlog import RawLog

if TYPE_CHECKING:
    from auvid.config import LogConfig

__all__ = ["Claim", "Probe", "ReadResult", "Reader", "HEAD_BYTES", "MAX_NAMES"]

HEAD_BYTES = 4096  # what a claim sees of a file
MAX_NAMES = 1000  # ... and of a folder, the first names in sorted order


class Claim(IntEnum):
    """How strongly a file's content is a reader's format; the strongest claim wins.

    ``NO``: the content rules the format out. ``POSSIBLE``: nothing rules it out (text, for
    CSV); taken only when no reader claims more, and then only if the suffix names no other
    format. ``STRUCTURE``: the content has the format's structure (a header row split by a
    delimiter); the suffix breaks a tie. ``MAGIC``: the format's magic bytes, or the file
    that defines a folder: proof, so the first reader to claim it takes the file.
    """

    NO = 0
    POSSIBLE = 1
    STRUCTURE = 2
    MAGIC = 3


@dataclass(frozen=True)
class Probe:
    """What a claim looks at: a file's first :data:`HEAD_BYTES` bytes and its size, or a
    folder's names (the first :data:`MAX_NAMES`, sorted)."""

    path: Path
    is_folder: bool = False
    head: bytes = b""
    size: int = 0
    names: tuple[str, ...] = ()

    @property
    def suffix(self) -> str:
        """The suffix, lower case (``".mcap"``): a hint, never proof."""
        return self.path.suffix.lower()

    @property
    def binary(self) -> bool:
        """Whether the head holds a NUL byte (no text format does)."""
        return b"\x00" in self.head


class ReadResult(NamedTuple):
    """What :meth:`Reader.read` returns: the raw log, the config used (None only for a
    partial read of a log without one) and which config that was, in words (``"none"``,
    the config's file, ``"embedded in x.mcap"``)."""

    raw: RawLog
    config: LogConfig | None
    config_source: str


class Reader(ABC):
    """One log format. Subclasses set the class attributes and implement both methods; the
    module defines ``READER``, an instance, and the registry lists the module.

    ``name`` is :attr:`RawLog.format` (``"mcap"``). ``title`` and ``suffixes`` name the format
    where auvid lists what it reads (``MCAP (.mcap)``); ``suffixes`` are the hint that breaks
    ties between equal claims. ``signature`` says in words how the content is recognised,
    for the refusal of a file named like the format that is not it. ``folders``: the format
    is a folder (a ROS 2 bag) and the reader claims folders only; otherwise files only.
    ``needs_config``: a log of this format cannot say where its signals are (CSV columns),
    so a full read without a config is refused, naming what the config maps (``maps``);
    a reader that finds its own config (an MCAP file's embedded one, an autopilot's
    parameters) sets it False and returns the config it used. ``merges_config``: a user's
    config may be partial, and the reader merges it over the log's own key by key
    (:func:`auvid.config.merge.merge_config`); ``read`` then takes a
    :class:`~auvid.config.logconfig.ConfigTable` too.

    The registry imports the module that defines ``READER`` to ask for its claim: keep it
    light, and import heavy libraries (mcap, pandas, pyulog) and the reading's own modules
    inside :meth:`read`.
    """

    name: ClassVar[str]
    title: ClassVar[str]
    suffixes: ClassVar[tuple[str, ...]] = ()
    signature: ClassVar[str]
    folders: ClassVar[bool] = False
    needs_config: ClassVar[bool] = True
    merges_config: ClassVar[bool] = False
    maps: ClassVar[str] = "signals"

    @abstractmethod
    def claim(self, probe: Probe) -> Claim:
        """How strongly the probed content is this format. Cheap, and never raises: content
        it cannot make sense of is ``Claim.NO``."""

    @abstractmethod
    def read(
        self, path: Path, config: LogConfig | None, *, salvage: bool, partial: bool
    ) -> ReadResult:
        """Read the signals ``config`` maps (or the config the log itself gives).

        ``salvage``: read the intact part of a damaged log, and say so in ``notes``; without
        it, damage is a LogError that names ``--salvage`` (a format without partial damage
        ignores it). ``partial`` (inspection): list every source with its numeric fields
        (``SourceInfo.fields``), and record a signal that cannot be read in ``missing``
        instead of raising; with no config at all, every signal is missing and the config
        returned is None. Every failure is a LogError that names the file.
        """

    def describe(self) -> str:
        """The format as auvid lists what it reads: ``MCAP (.mcap)``."""
        where = ", ".join(self.suffixes) if self.suffixes else ""
        kind = "a folder" if self.folders else ""
        inside = "; ".join(x for x in (where, kind) if x)
        return f"{self.title} ({inside})" if inside else self.title
