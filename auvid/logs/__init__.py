"""Flight logs in: MCAP (ROS 2, JSON, protobuf) and CSV readers -> one conditioned FlightLog.

:func:`read_log` is the entry point: a path (and a config, unless the MCAP file embeds one)
in, a :class:`FlightLog` on a uniform grid out, carrying the config it was read with.
"""

from __future__ import annotations

import os
from pathlib import Path

from auvid.config import LogConfig, load_log_config
from auvid.errors import ConfigError, LogError
from auvid.logs.condition import condition
from auvid.logs.flightlog import Conditioning, FlightLog, RawLog, SignalConditioning

__all__ = [
    "FlightLog",
    "RawLog",
    "Conditioning",
    "SignalConditioning",
    "read_raw",
    "read_log",
    "detect_format",
]

MCAP_MAGIC = b"\x89MCAP"


def detect_format(path: Path) -> str:
    """ "mcap" or "csv", from the file's first bytes; a missing, special or unreadable file
    is a LogError. The file becomes an input of the current command (never overwritten)."""
    from auvid.output import add_input

    try:
        if not path.exists():
            raise LogError(f"{path}: no such log file; check the path")
        if not path.is_file():
            raise LogError(f"{path}: is not a file")
        add_input(path)
        with path.open("rb") as f:
            head = f.read(4096)
    except OSError as e:
        raise LogError(f"{path}: cannot be read ({e.strerror})") from None
    except ValueError as e:  # a NUL in the path
        raise LogError(f"{str(path)!r}: not a usable path ({e})") from None
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if not head:
        raise LogError(f"{path}: the file is empty")
    if path.suffix.lower() == ".mcap":
        raise LogError(f"{path}: named .mcap but does not start with the MCAP magic bytes")
    if b"\x00" in head:
        raise LogError(f"{path}: neither an MCAP nor a CSV file (binary content)")
    return "csv"


def read_raw(
    path: str | Path, config: LogConfig | None, salvage: bool = False, partial: bool = False
) -> tuple[RawLog, LogConfig | None, str]:
    """Read a log; returns the raw signals, the config used and which config that was.

    ``partial`` (for inspection) records unreadable signals in ``RawLog.missing`` instead of
    raising; the config is then None when an MCAP log has none and none was given.
    """
    p = Path(path)
    fmt = detect_format(p)
    if fmt == "mcap":
        from auvid.logs.mcaplog import read_mcap

        return read_mcap(p, config, salvage, partial)
    from auvid.logs.csvlog import read_csv

    if config is None:
        if partial:  # inspection: the columns, for writing the config
            return read_csv(p, None, partial), None, "none"
        raise LogError(f"{p}: a CSV log needs --config configs/<vehicle>.toml to map its columns")

    return read_csv(p, config, partial), config, config.source


def read_log(
    path: str | Path, config: str | Path | LogConfig | None = None, salvage: bool = False
) -> FlightLog:
    """Read and condition a flight log.

    ``config`` is a log config file, a :class:`LogConfig`, or None to use the config embedded
    in an MCAP file. ``salvage`` reads the intact part of a damaged MCAP file. The log
    carries the config it was read with (``log.config``) and which one that was
    (``log.config_source``).
    """
    if not isinstance(path, str | os.PathLike):
        raise LogError(f"read_log: give the log's path (str or Path), not {type(path).__name__}")
    if config is not None and not isinstance(config, str | os.PathLike | LogConfig):
        raise ConfigError(
            f"read_log: config must be a config file's path or a LogConfig, not "
            f"{type(config).__name__}"
        )
    cfg = load_log_config(config) if isinstance(config, str | os.PathLike) else config
    raw, used_cfg, used = read_raw(Path(path), cfg, salvage)
    assert used_cfg is not None  # a full read raises when there is no config
    return condition(raw, used_cfg, used)
