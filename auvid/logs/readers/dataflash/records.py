"""The records of a DataFlash log, decoded with numpy: pymavlink's DFReader indexes the file
(its compiled indexer finds every record's offset by type, following FMT's lengths) and
parses FMT, UNIT, MULT and FMTU; the columns of the types auvid needs are then gathered at
those offsets in one numpy pass per column, instead of one Python object per message.

Values come out in the base unit the log's FMTU gives the column: a format character with
its own multiplier (``c``: int16 x 0.01, ``L``: x 1e-7, ...) is applied as DFReader does;
other columns take their FMTU multiplier (MULT: ``B`` is 0.01). DFReader's per-message
parse is the reference the tests check these against.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.errors import LogError
from auvid.logs.readers.common import STRUCT_NUMPY, quiet

__all__ = ["DataFlashIndex", "Records", "open_index"]

Array = NDArray[np.float64]

FMT_LENGTH = 89  # an FMT record's own length: type, length, name, format, columns
MAX_OFFSETS = 50_000_000  # records; a one-hour log holds a few million


@dataclass(frozen=True)
class Records:
    """The records of one type: each column by name (numbers as float64 in the base unit,
    strings as str), the unit of each, and how many records there were."""

    name: str
    columns: dict[str, Any]
    units: dict[str, str]
    count: int

    def __getitem__(self, column: str) -> Any:
        return self.columns[column]


class DataFlashIndex:
    """A DataFlash file indexed: its formats, units and multipliers, the offsets of every
    record by type, where the last whole record ends, and the bytes in no record."""

    def __init__(self, path: Path, reader: Any) -> None:
        self.path = path
        self.reader = reader
        self.size = int(reader.data_len)
        self.data = (
            np.frombuffer(reader.data_map, dtype=np.uint8) if self.size else np.zeros(0, np.uint8)
        )
        self.formats = reader.formats
        self.name_to_id: dict[str, int] = dict(reader.name_to_id)
        self.units = dict(reader.unit_lookup)
        self.mults = dict(reader.mult_lookup)
        self._offsets: dict[int, NDArray[np.int64]] = {}
        whole_end = 0
        in_records = 0
        for t, offs in enumerate(reader.offsets):
            if not offs or t not in self.formats:
                continue
            n = self.formats[t].len
            o = np.asarray(offs, dtype=np.int64)
            o = o[o + n <= self.size]
            self._offsets[t] = o
            if o.size:
                whole_end = max(whole_end, int(o[-1]) + n)
                in_records += int(o.size) * n
        self.whole_end = whole_end
        self.skipped = max(whole_end - in_records, 0)  # bytes before the end in no record
        self._fmtu: dict[int, tuple[str, str]] = {}
        self._fmtu = self._read_fmtu()

    @property
    def longest_record(self) -> int:
        """The longest record the log's formats define (bytes): a log cut off mid-write
        loses less than this at its end."""
        return max((int(f.len) for f in self.formats.values()), default=FMT_LENGTH)

    def lying_formats(self) -> dict[str, tuple[int, int]]:
        """Each format whose length does not match its own format string, by name: (the
        length its FMT gives, the length its format makes). A damaged FMT record: the indexer
        then steps through that type's records by a wrong length."""
        lies = {}
        for f in self.formats.values():
            try:
                made = struct.calcsize(f.msg_struct) + 3
            except (struct.error, AttributeError, TypeError):
                continue
            if made != f.len:
                lies[str(f.name)] = (int(f.len), made)
        return lies

    def count(self, name: str) -> int:
        t = self.name_to_id.get(name)
        return 0 if t is None else int(self._offsets.get(t, np.zeros(0)).size)

    def counts(self) -> dict[str, int]:
        return {self.formats[t].name: int(o.size) for t, o in self._offsets.items() if o.size}

    def columns_of(self, name: str) -> list[str]:
        t = self.name_to_id.get(name)
        return [] if t is None else list(self.formats[t].columns)

    def _read_fmtu(self) -> dict[int, tuple[str, str]]:
        out: dict[int, tuple[str, str]] = {}
        rec = self.records("FMTU", raw_units=True)
        if rec is None:
            return out
        for ftype, units, mults in zip(
            rec.columns.get("FmtType", []),
            rec.columns.get("UnitIds", []),
            rec.columns.get("MultIds", []),
            strict=False,
        ):
            out[int(ftype)] = (str(units), str(mults))
        return out

    def records(
        self, name: str, columns: list[str] | None = None, raw_units: bool = False
    ) -> Records | None:
        """The records of type ``name`` (only ``columns``, or all), or None when the log
        has none; values scaled to their FMTU base unit unless ``raw_units``."""
        t = self.name_to_id.get(name)
        if t is None or t not in self._offsets:
            return None
        fmt = self.formats[t]
        offs = self._offsets[t]
        codes = _codes(fmt.msg_struct)
        if codes is None or struct.calcsize(fmt.msg_struct) != fmt.len - 3:
            raise LogError(
                f"{self.path}: the DataFlash log's FMT for {name} does not match its length "
                f"({fmt.len} bytes); the log is damaged"
            )
        unit_ids, mult_ids = self._fmtu.get(t, ("", ""))
        out: dict[str, Any] = {}
        units: dict[str, str] = {}
        pos = 3
        for i, (col, code) in enumerate(zip(fmt.columns, codes, strict=False)):
            width = struct.calcsize("<" + code)
            if columns is None or col in columns:
                out[col] = self._column(offs, pos, width, code)
                if not raw_units:
                    out[col], units[col] = self._scaled(out[col], fmt, i, unit_ids, mult_ids)
            pos += width
        return Records(name, out, units, int(offs.size))

    def _column(self, offs: NDArray[np.int64], at: int, width: int, code: str) -> Any:
        n = int(offs.size)
        buf = np.empty((n, width), dtype=np.uint8)
        for k in range(width):
            buf[:, k] = self.data[offs + (at + k)]
        if code.endswith("s"):  # each distinct string decoded once (a log repeats them)
            distinct, inverse = np.unique(buf.view(f"S{width}").reshape(n), return_inverse=True)
            text = [bytes(b).split(b"\0", 1)[0].decode("latin-1") for b in distinct.tolist()]
            return np.asarray(text, dtype=object)[inverse.reshape(n)].tolist() if n else []
        return buf.reshape(-1).view(np.dtype(STRUCT_NUMPY[code])).astype(np.float64)

    def _scaled(self, v: Any, fmt: Any, i: int, unit_ids: str, mult_ids: str) -> tuple[Any, str]:
        unit = self.units.get(unit_ids[i], "") if i < len(unit_ids) else ""
        if unit == "UNKNOWN":
            unit = ""
        if isinstance(v, list):
            return v, unit
        own = fmt.msg_mults[i] if i < len(fmt.msg_mults) else None
        if own is not None:
            return v * own, unit
        mult = self.mults.get(mult_ids[i]) if i < len(mult_ids) else None
        if mult not in (None, 0.0, 1.0):
            return v * mult, unit
        return v, unit


def _codes(msg_struct: str) -> list[str] | None:
    """The struct codes of a format (``<QhhH4s`` -> Q, h, h, H, 4s)."""
    out = []
    i = 1 if msg_struct.startswith("<") else 0
    while i < len(msg_struct):
        j = i
        while j < len(msg_struct) and msg_struct[j].isdigit():
            j += 1
        if j >= len(msg_struct):
            return None
        c = msg_struct[j]
        if c == "s":
            out.append(msg_struct[i : j + 1])
        elif c in STRUCT_NUMPY and j == i:
            out.append(c)
        else:
            return None
        i = j + 1
    return out


def _indexer() -> type:
    """DFReader_binary without its clock search: without GPS (every underwater log), that
    search parses every message of the log in Python; auvid's times are TimeUS itself."""
    from pymavlink import DFReader

    class Indexer(DFReader.DFReader_binary):
        def init_clock(self) -> None:
            self._rewind(keep_messages=True)
            self.clock = DFReader.DFReaderClock_usec()
            self._rewind(keep_messages=True)

    return Indexer


def open_index(path: Path) -> DataFlashIndex:
    """Index a DataFlash file with DFReader (quietly); every failure a LogError naming it."""
    try:
        with quiet():
            reader = _indexer()(str(path), zero_time_base=False)
    except (OSError, ValueError) as e:
        raise LogError(f"{path}: not a readable DataFlash log ({e})"[:300]) from None
    except MemoryError:
        raise LogError(
            f"{path}: not a usable DataFlash log (it claims more memory than a log can)"
        ) from None
    except Exception as e:  # DFReader's own: an FMT it cannot parse, a bad format character
        raise LogError(
            f"{path}: not a readable DataFlash log ({type(e).__name__}: {e})"[:300]
        ) from None
    try:
        with quiet():  # (DFReader prints what it skips while it reads)
            return DataFlashIndex(path, reader)
    except LogError:
        raise
    except Exception as e:
        raise LogError(
            f"{path}: not a readable DataFlash log ({type(e).__name__}: {e})"[:300]
        ) from None
