"""Numbers as text, one way for every output (terminal, HTML, Markdown)."""

from __future__ import annotations

import math
from typing import Any

__all__ = [
    "num",
    "poles_text",
    "controller_text",
    "spans_text",
    "fitted_lines",
    "window_lines",
    "windowed",
    "fin_in_commands",
    "peak_fin_text",
    "loop_parts",
    "gain_columns",
    "trim_text",
]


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


def fin_in_commands(design: dict[str, Any]) -> bool:
    """Whether a design report's fin demands are the autopilot's command (delta logged as
    the command, no fin per command): its peaks are shown as a command against the clamp of
    +-1, never as degrees."""
    return "command" in str((design.get("units") or {}).get("peak_fin_deg, fin_*", ""))


def trim_text(report: dict[str, Any]) -> str | None:
    """A fit report's fin trim offsets, both models, in the fin's unit (a command's offset is
    a few thousandths: three significant digits of it); None where none was estimated. A
    trim written as null while estimated lay beyond +-45 deg (flag degenerate_fit)."""
    s, t = report["second_order"], report["third_order"]
    estimated = bool(((report.get("config") or {}).get("fit") or {}).get("estimate_trim"))
    if s.get("trim_deg") is None and t.get("trim_deg") is None and not estimated:
        return None
    unit = ((report.get("units") or {}).get("rms") or {}).get("delta", "deg")
    fmt = ".3g" if unit == "command" else ".3f"
    odd = "degenerate, beyond +-45" if estimated else "-"

    def deg(v: Any) -> str:
        if v is None:
            return odd if estimated else "not estimated"
        return ", ".join(
            odd if x is None else f"{x:{fmt}}" for x in (v if isinstance(v, list) else [v])
        )

    return (
        f"fin trim offset: {deg(s['trim_deg'])} {unit} (second order), "
        f"{deg(t['trim_deg'])} {unit} (third order)"
    )


def gain_columns(design: dict[str, Any]) -> list[str]:
    """The gains table's columns, in the units of the report's gains: rad/rad and s, or
    command per rad and per rad/s where delta is the autopilot's command."""
    kp, kd = ("command/rad", "command s/rad") if fin_in_commands(design) else ("rad/rad", "s")
    return ["gain set", f"Kp [{kp}]", f"Kd [{kd}]", "gamma_p", "gamma_d"]


def peak_fin_text(flight: dict[str, Any], command: bool, saturated: str) -> str:
    """A flight's peak fin demand (deg, or as a command), ``saturated`` after it if so."""
    p = flight["peak_fin_deg"]
    v = f"{math.radians(p):.2f}" if command else f"{p:.1f}"
    return v + (saturated if flight["saturated"] else "")


def loop_parts(loop: dict[str, Any], sources: bool) -> list[str]:
    """A design report's loop as it will run (it has a rate), part by part: rate, delay,
    servo, rate limit and fin limit, each with where it came from if ``sources``."""
    src = loop.get("sources") or {}

    def said(key: str) -> str:
        where = "as given" if src.get(key) == "settings" else src.get(key, "")
        return f" ({where})" if sources and where else ""

    parts = [
        f"{loop['rate_hz']:g} Hz{said('rate_hz')}",
        f"delay {1e3 * loop['delay_s']:.1f} ms{said('delay_s')}",
    ]
    if loop.get("actuator_bandwidth_hz") is not None:
        parts.append(f"servo {loop['actuator_bandwidth_hz']:g} Hz")
    if loop.get("actuator_rate_limit_deg_s") is not None:
        parts.append(f"rate limit {loop['actuator_rate_limit_deg_s']:g} deg/s")
    lim, where = loop.get("fin_limit_deg"), str(src.get("fin_limit_deg", ""))
    if lim is not None:
        parts.append(f"fin limit {lim:g} deg{said('fin_limit_deg')}")
    else:  # in command units: why it cannot be checked
        parts.append(f"fin limit {where if where.startswith('not checkable') else 'unknown'}")
    return parts


def spans_text(spans: list[dict[str, Any]]) -> str:
    """``[{start_s, end_s, mode}]`` as ``STABILIZE 10.0-190.0 s, ...``."""
    return ", ".join(
        f"{sp.get('mode') or 'log'} {sp['start_s']:.1f}-{sp['end_s']:.1f} s" for sp in spans
    )


def windowed(report: dict[str, Any]) -> bool:
    """Whether a fit (or inspect) report cut its log into windows within the flying time: a
    span left out inside it (an autopilot's time outside its flying spans is the gating's),
    or windows set by hand or several windows of one log without flying spans; a log fitted
    whole has no windows lines and no windows figure."""
    wins = report.get("windows") or []
    ex = report.get("excluded") or []
    flying = (report.get("log") or {}).get("flying")
    if flying is not None:
        ex = [
            x
            for x in ex
            if any(x["start_s"] < f["end_s"] and x["end_s"] > f["start_s"] for f in flying)
        ]
        return bool(ex) or any(w["reason"] == "set by hand" for w in wins)
    return bool(ex) or len({w.get("file", "") for w in wins}) < len(wins)


MAX_SPAN_LINES = 12


def window_lines(r: dict[str, Any]) -> list[tuple[str, bool]]:
    """The windows a fit cut its log into, and each span left out with why (a line each,
    whether it is a warning: a loop that did not fly the law, a fin on its limit); none for
    a log fitted whole."""
    if not windowed(r):
        return []
    wins, ex = r.get("windows") or [], r.get("excluded") or []

    def where(s: dict[str, Any]) -> str:
        name = f"{s['file']}: " if s.get("file") else ""
        return f"{name}{s['start_s']:.1f}-{s['end_s']:.1f} s"

    fitted = sum(w["end_s"] - w["start_s"] for w in wins)
    out = [
        (
            f"fitted: {len(wins)} window(s), {fitted:.1f} s: "
            + ", ".join(where(w) for w in wins)
            + " (s from the log's first sample; each its own initial state and trim)",
            False,
        )
    ]
    for x in ex[:MAX_SPAN_LINES]:
        warn = not x["reason"].startswith(("not excited", "shorter than"))
        out.append((f"left out: {where(x)}: {x['reason']}", warn))
    if len(ex) > MAX_SPAN_LINES:
        out.append(
            (f"left out: {len(ex) - MAX_SPAN_LINES} more spans (the report's excluded)", False)
        )
    return out


def fitted_lines(r: dict[str, Any]) -> list[tuple[str, bool]]:
    """What of an autopilot's log a fit report fitted (its flying spans, or the whole log
    with gating off), the spans left out, and whether it is in command units: each a line,
    and whether it is a warning."""
    out: list[tuple[str, bool]] = []
    g = r.get("gating")
    if g is not None:
        lg = r["log"]
        if g["applied"]:
            spans = [
                {
                    "start_s": x["window_s"][0],
                    "end_s": x["window_s"][1],
                    "mode": (x.get("flying") or [{}])[0].get("mode", ""),
                }
                for x in r["logs"]
            ]
            out.append(
                (
                    f"fitted: the flying time, {g['fitted_s']:.1f} of {lg['duration_s']:.1f} s "
                    f"({spans_text(spans)}; s from the log's first sample)",
                    False,
                )
            )
        else:
            flying = spans_text(lg.get("flying") or []) or "none"
            out.append(
                (
                    f"fitted: the whole log, {g['fitted_s']:.1f} s ([fit] gating = false; its "
                    f"flying time is {flying})",
                    True,
                )
            )
        out += [(f"left out: {why}", True) for why in g.get("left_out") or []]
    out += window_lines(r)
    if r.get("command_units"):
        out.append((f"note: {r['command_units']}", True))
    return out
