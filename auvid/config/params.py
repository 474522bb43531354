"""Autopilot parameter files: Mission Planner ``.param`` and QGroundControl ``.params``.

- Mission Planner (ArduPilot): one ``NAME,VALUE`` per line (also ``NAME VALUE`` or
  ``NAME<tab>VALUE``), ``#`` comments;
- QGroundControl (PX4 or ArduPilot): tab-separated ``vehicle id, component id, name, value,
  type`` lines, ``#`` comments (its header says so).

Either is read by its content, whatever the suffix. :func:`write_params` writes either form.
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from auvid.errors import ConfigError
from auvid.output import add_input

__all__ = ["ParamFile", "read_params", "parse_params", "write_params", "MAX_PARAM_BYTES"]

MAX_PARAM_BYTES = 4_000_000  # a full ArduPilot dump is about 50 kB
_NAME = re.compile(r"^[A-Z][A-Z0-9_]{0,31}$")
# MAVLink parameter types by their id (QGroundControl's last column): 9 is REAL32.
QGC_REAL32, QGC_INT32 = 9, 6


@dataclass(frozen=True)
class ParamFile:
    """The parameters of a file, by name, with the format it was in and its SHA-256."""

    path: str
    format: str  # "mission-planner" or "qgc"
    values: dict[str, float]
    sha256: str
    types: dict[str, int] = field(default_factory=dict)

    def get(self, name: str, default: float | None = None) -> float | None:
        return self.values.get(name, default)

    def need(self, name: str, why: str) -> float:
        """The value of ``name``, or a ConfigError naming it and the file."""
        if name not in self.values:
            raise ConfigError(
                f"{self.path}: has no {name}, which {why} needs; export the full parameter "
                "list from the autopilot (Mission Planner: Config > Full Parameter List > Save; "
                "QGroundControl: Parameters > Tools > Save to file)"
            )
        return self.values[name]


def _number(path: str, lineno: int, name: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ConfigError(f"{path}: line {lineno}: {name} = {text!r} is not a number") from None
    if not math.isfinite(v):
        raise ConfigError(f"{path}: line {lineno}: {name} = {text} is not finite")
    return v


def parse_params(text: str, path: str = "<params>") -> ParamFile:
    """A parameter file's text -> :class:`ParamFile`, its format told by its content."""
    rows = [
        (i, line.strip())
        for i, line in enumerate(text.splitlines(), 1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not rows:
        raise ConfigError(f"{path}: holds no parameters (every line is empty or a # comment)")
    qgc = all(len(r.split("\t")) >= 4 for _, r in rows)
    values: dict[str, float] = {}
    types: dict[str, int] = {}
    first: dict[str, int] = {}  # the line each name is set on
    for lineno, row in rows:
        if qgc:
            parts = row.split("\t")
            name, value = parts[2].strip(), parts[3].strip()
            if len(parts) > 4 and parts[4].strip().isdigit():
                types[name] = int(parts[4])
        else:
            parts = [p for p in re.split(r"[,\s]+", row) if p]
            if len(parts) != 2:
                raise ConfigError(
                    f"{path}: line {lineno}: {row[:60]!r} is neither NAME,VALUE (Mission "
                    "Planner) nor a tab-separated QGroundControl line; is this a parameter file?"
                )
            name, value = parts
        if not _NAME.match(name):
            raise ConfigError(
                f"{path}: line {lineno}: {name[:40]!r} is not a parameter name (capitals, digits "
                "and _, at most 32)"
            )
        if name in first:  # which one the autopilot took is not for auvid to guess
            raise ConfigError(
                f"{path}: line {lineno}: {name} again (line {first[name]} sets it too): "
                "a parameter is set once; keep the line with the value that flew"
            )
        first[name] = lineno
        values[name] = _number(path, lineno, name, value)
    sha = hashlib.sha256(text.encode()).hexdigest()
    return ParamFile(path, "qgc" if qgc else "mission-planner", values, sha, types)


def read_params(path: str | Path) -> ParamFile:
    """Read a parameter file (either format, by content)."""
    p = Path(path)
    try:
        if p.exists() and not p.is_dir() and not p.is_file():  # a device or a pipe: no end
            raise ConfigError(f"{p}: is not a file (a device or a pipe); give the parameter file")
        size = p.stat().st_size
        if size > MAX_PARAM_BYTES:
            raise ConfigError(
                f"{p}: {size} bytes is not a parameter file (a full dump is about 50 kB)"
            )
        data = p.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{p}: parameter file not found") from None
    except IsADirectoryError:
        raise ConfigError(f"{p}: is a folder; give the parameter file") from None
    except OSError as e:
        raise ConfigError(f"{p}: cannot be read ({e.strerror})") from None
    add_input(p)  # a command's outputs never replace it
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(
            f"{p}: is not text; give a Mission Planner .param or QGroundControl .params file"
        ) from None
    return parse_params(text, str(p))


def write_params(
    values: dict[str, float], fmt: str, *, types: dict[str, int] | None = None, header: str = ""
) -> str:
    """The text of a parameter file: ``fmt`` "mission-planner" (``NAME,VALUE``) or "qgc"
    (tab-separated, vehicle 1, component 1, each value with its MAVLink type)."""
    lines = [f"# {line}" for line in header.splitlines()] if header else []
    for name, v in values.items():
        t = (types or {}).get(name, QGC_REAL32)
        text = str(int(v)) if t != QGC_REAL32 and float(v).is_integer() else f"{v:.9g}"
        if fmt == "qgc":
            lines.append(f"1\t1\t{name}\t{text}\t{t}")
        else:
            lines.append(f"{name},{text}")
    return "\n".join(lines) + "\n"
