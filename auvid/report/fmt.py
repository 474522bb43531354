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


def controller_text(c: dict[str, Any] | None) -> str:
    """The controller that flew, in a line: its law's gains and how it ran."""
    if not c:
        return "controller: unknown"
    if c.get("type") == "none":
        return "controller: none (open loop: the logged fin drives the model)"
    if isinstance(c.get("parameters"), dict):  # an autopilot's law, by its parameters
        params = ", ".join(f"{k} = {v:g}" for k, v in c["parameters"].items())
        rate = f" at {c['rate_hz']:g} Hz" if c.get("rate_hz") else " at the log's rate"
        fpc = c.get("fin_per_command_deg")
        fin = f"fin {fpc:g} deg per command" if fpc is not None else "fin per command not given"
        return f"controller: {c['type']}{rate} ({params}; {fin})"
    if c.get("type") == "statespace":
        n = len(c.get("A") or [])
        return f"controller: state space, {n} state(s), at {c.get('rate_hz', 0):g} Hz"
    gains = ", ".join(f"{k} = {c[k]:g}" for k in ("kp", "kd", "ki") if c.get(k))
    if c.get("sampled"):
        how = f"digital at the log's samples, {c.get('delay_samples', 0)} sample(s) to the fin"
    else:
        how = "continuous law"
    lim = c.get("fin_limit_deg")
    return f"controller: {gains or 'no gains'} ({how}" + (
        f"; fin limit {lim:g} deg)" if lim is not None else ")"
    )
