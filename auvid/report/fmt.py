"""Numbers as text, one way for every output (terminal, HTML, Markdown)."""

from __future__ import annotations

from typing import Any

__all__ = ["num", "poles_text"]


def num(x: Any, fmt: str = ".3f", none: str = "") -> str:
    """``x`` formatted, or ``none`` for a missing (None) number."""
    return none if x is None else format(x, fmt)


def poles_text(poles: list[list[float]]) -> str:
    """[re, im] pairs as ``-0.500, -1.000+2.000j``."""
    parts = []
    for re, im in poles:
        parts.append(f"{re:.3f}" if abs(im) < 1e-12 else f"{re:.3f}{im:+.3f}j")
    return ", ".join(parts)
