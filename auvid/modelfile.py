"""Model files: a JSON with ``second_order`` and optionally ``third_order``, or a fit report.

``{"second_order": {"A33": .., "A34": .., "B31": ..},
   "third_order": {"num": [b1, b0], "den": [1, a2, a1, a0]}}``

A fit report (``reports/*.fit.json``) has the same two keys, so either works as MODEL.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from auvid.errors import ModelError
from auvid.models import ModelPair, SecondOrderModel, ThirdOrderModel

__all__ = ["load_model_file", "parse_models", "newest_fit_report"]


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
    try:
        g0 = SecondOrderModel(A33=float(so["A33"]), A34=float(so["A34"]), B31=float(so["B31"]))
    except (TypeError, ValueError):
        raise ModelError(f"{source}: second_order A33, A34, B31 must be numbers") from None
    except ModelError as e:
        raise ModelError(f"{source}: second_order: {e}") from None
    to = data.get("third_order")
    g3 = None
    if to is not None:
        if not isinstance(to, dict) or "num" not in to or "den" not in to:
            raise ModelError(
                f'{source}: third_order must be {{"num": [b1, b0], "den": [1, a2, a1, a0]}}'
            )
        try:
            g3 = ThirdOrderModel.from_tf(to["num"], to["den"])
        except ModelError as e:
            raise ModelError(f"{source}: {e}") from None
    return ModelPair(g0, g3, source)


def load_model_file(path: str | Path) -> ModelPair:
    p = Path(path)
    if not p.is_file():
        raise ModelError(f"{p}: no such model file; give a model JSON or a fit report")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise ModelError(f"{p}: cannot be read ({e})") from None
    except json.JSONDecodeError as e:
        raise ModelError(f"{p}: not valid JSON (line {e.lineno}: {e.msg})") from None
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
