"""Model files: a JSON with ``second_order`` and optionally ``third_order``, or a fit report.

``{"second_order": {"A33": .., "A34": .., "B31": ..},
   "third_order": {"num": [b1, b0], "den": [1, a2, a1, a0]}}``

A fit report (``reports/*.fit.json``) has the same two keys, so either works as MODEL.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from auvid.config.bounds import check
from auvid.errors import ModelError, show
from auvid.models import ModelPair, SecondOrderModel, ThirdOrderModel

__all__ = ["load_model_file", "parse_models", "newest_fit_report", "MAX_MODEL_BYTES"]

# A model file is a few hundred bytes, a fit report a few kilobytes.
MAX_MODEL_BYTES = 16 * 2**20


def _coefficient(source: str, where: str, name: str, value: Any) -> float:
    """A coefficient as a model file may give it: a number within the model bounds."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ModelError(f"{source}: {where} {name} = {show(value)} must be a number")
    return float(
        check("coefficient", value, param=f"{where} {name}", where=source, error=ModelError)
    )


def parse_models(data: Any, source: str) -> ModelPair:
    """The models in a parsed model file or fit report, every coefficient checked."""
    if not isinstance(data, dict):
        raise ModelError(f"{source}: expected a JSON object with 'second_order'")
    so = data.get("second_order")
    if not isinstance(so, dict):
        raise ModelError(f'{source}: missing \'second_order\' {{"A33": .., "A34": .., "B31": ..}}')
    missing = [k for k in ("A33", "A34", "B31") if k not in so]
    if missing:
        raise ModelError(f"{source}: second_order lacks {', '.join(missing)}")
    c = {k: _coefficient(source, "second_order", k, so[k]) for k in ("A33", "A34", "B31")}
    # the fin's authority: gains scale as 1 / B31, so a vanishing B31 gives no design
    check("B31", c["B31"], param="second_order B31", where=source, error=ModelError)
    g0 = SecondOrderModel(**c)
    to = data.get("third_order")
    g3 = None
    if to is not None:
        shape = f'{source}: third_order must be {{"num": [b1, b0], "den": [1, a2, a1, a0]}}'
        if not isinstance(to, dict) or "num" not in to or "den" not in to:
            raise ModelError(shape)
        num, den = to["num"], to["den"]
        if not (isinstance(num, list) and isinstance(den, list)):
            raise ModelError(shape)
        for label, values in (("num", num), ("den", den)):
            for i, v in enumerate(values):
                _coefficient(source, "third_order", f"{label}[{i}]", v)
        try:
            g3 = ThirdOrderModel.from_tf(num, den)
        except ModelError as e:
            raise ModelError(f"{source}: {e}") from None
        for k in ("b1", "b0", "a2", "a1", "a0"):  # after den is made monic
            _coefficient(source, "third_order", k, getattr(g3, k))
    return ModelPair(g0, g3, source)


def load_model_file(path: str | Path) -> ModelPair:
    from auvid.output import add_input

    p = Path(path)
    try:
        if not p.exists():
            raise ModelError(f"{p}: no such model file; give a model JSON or a fit report")
        if not p.is_file():
            raise ModelError(f"{p}: is not a file; give a model JSON or a fit report")
        add_input(p)
        if p.stat().st_size > MAX_MODEL_BYTES:
            raise ModelError(f"{p}: {p.stat().st_size} bytes is not a model file or fit report")
        text = p.read_text(encoding="utf-8")
    except (OSError, ValueError) as e:  # unreadable, not UTF-8, a NUL in the path
        raise ModelError(f"{p}: cannot be read ({e})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise ModelError(f"{p}: not valid JSON (line {e.lineno}: {e.msg})") from None
    except (ValueError, RecursionError) as e:  # a 5000-digit number, nesting beyond reason
        raise ModelError(
            f"{p}: not a model file ({type(e).__name__}: nested or sized beyond reason)"
        ) from None
    return parse_models(data, str(p))


def newest_fit_report(directory: str | Path = "reports") -> Path:
    """The most recently written ``*.fit.json`` in ``directory``."""
    d = Path(directory)
    found = sorted(d.glob("*.fit.json"), key=lambda p: p.stat().st_mtime) if d.is_dir() else []
    if not found:
        raise ModelError(
            f"no MODEL given and no fit report in {d}/: run `auvid fit LOG` first, "
            "or pass a model JSON (see sample_logs/vt475-nominal.model.json)"
        )
    return found[-1]
