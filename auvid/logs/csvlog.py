"""CSV flight logs: a header row, a time column in seconds, any delimiter (sniffed)."""

from __future__ import annotations

import difflib
import math
from pathlib import Path

import numpy as np

from auvid.config import LogConfig
from auvid.errors import LogError
from auvid.logs.condition import sample_rate
from auvid.logs.flightlog import RawLog, RawSignal, SourceInfo

__all__ = ["read_csv"]


def read_csv(path: Path, config: LogConfig, partial: bool = False) -> RawLog:
    import pandas as pd

    try:
        df = pd.read_csv(path, sep=None, engine="python")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, ValueError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise LogError(f"{path}: not a readable CSV ({msg}); it needs a header row") from None
    df.columns = [str(c).strip() for c in df.columns]
    cols = list(df.columns)

    def column(name: str, what: str) -> np.ndarray:
        if name not in df.columns:
            near = difflib.get_close_matches(name, cols, n=1, cutoff=0.4)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise LogError(
                f"{path}: no column {name!r} for {what}{hint} Columns: {', '.join(cols)}"
            )
        values = pd.to_numeric(df[name], errors="coerce").to_numpy(dtype=float)
        bad = np.nonzero(np.isnan(values) & df[name].notna().to_numpy())[0]
        if bad.size:
            i = int(bad[0])
            raise LogError(
                f"{path}: column {name!r} row {i + 2} holds {str(df[name].iloc[i])!r}, not a "
                "number; fix or remove that row"
            )
        return values

    t = column(config.signals.time, "time ([signals] time)")
    found = sample_rate(t)
    rate = found if math.isfinite(found) else None
    signals = {}
    missing = {}
    for s, spec in config.signals.mapped().items():
        if spec.transform is not None:
            raise LogError(
                f"{config.source} [signals] {s}: transform {spec.transform!r} applies to MCAP "
                "messages; a CSV column is already a number"
            )
        try:
            what = f"[signals] {s}"
            if s == "theta_r":
                what += (
                    " (a closed-loop log needs the commanded pitch; for an open-loop log set "
                    '[controller] type = "none")'
                )
            v = column(spec.source, what)
        except LogError as e:
            if not partial:
                raise
            missing[s] = str(e)
            continue
        signals[s] = RawSignal(s, spec.source, t, spec.scale * v + spec.offset)
    sources = tuple(SourceInfo(c, str(df[c].dtype), int(df[c].notna().sum()), rate) for c in cols)
    return RawLog(str(path), "csv", signals, sources, missing=missing)
