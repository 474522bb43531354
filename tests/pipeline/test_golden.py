"""The fit and design reports of the golden cases (tests/golden/cases.py) are what they were
when captured: a restructuring must not move a number. Within 1e-12 relative or 1e-12
absolute: the same arithmetic in another order may differ in the last bits (1e-16 of each
value), which the fit's optimum and the design's root searches do not amplify beyond 1e-12
(measured: equal to the bit on the machine that captured them)."""

from __future__ import annotations

import json
import math
from typing import Any

import pytest

from tests.golden.cases import CASES, HERE, compute

RTOL = ATOL = 1e-12


def _differences(a: Any, b: Any, path: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{path}.{k}: only in one" for k in sorted(set(a) ^ set(b))]
        for k in sorted(set(a) & set(b)):
            out += _differences(a[k], b[k], f"{path}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} items, not {len(b)}"]
        return [
            d
            for i, (x, y) in enumerate(zip(a, b, strict=True))
            for d in _differences(x, y, f"{path}[{i}]")
        ]
    if (
        isinstance(a, bool)
        or isinstance(b, bool)
        or not (isinstance(a, int | float) and isinstance(b, int | float))
    ):
        return [] if a == b else [f"{path}: {a!r} != {b!r}"]
    if math.isnan(a) and math.isnan(b):
        return []
    if a == b or abs(a - b) <= max(ATOL, RTOL * max(abs(a), abs(b))):
        return []
    return [f"{path}: {a!r} != {b!r}"]


@pytest.mark.parametrize("name", sorted(CASES))
def test_reports_are_as_captured(name: str) -> None:
    golden = json.loads((HERE / f"{name}.json").read_text())
    diffs = _differences(compute(name), golden)
    assert not diffs, f"{len(diffs)} values moved, the first: " + "; ".join(diffs[:8])
