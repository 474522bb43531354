"""The config an autopilot log gives itself: its signals and the law that flew, from its
own messages and parameters, each choice recorded with where it came from.

A reader of an autopilot log (ULog, DataFlash, telemetry) finds which of its messages hold
theta, q, theta_r and the command, and hands them here with the log's identity and
parameters. The law:

- PX4 with MAV_TYPE 12 (submarine) and UUV_PITCH_P: ``px4-uuv`` (UUV_PITCH_P/D; it runs at
  the rate of the logged command, so no rate is set);
- PX4 with MC_PITCH_P: ``px4-mc`` (MC_PITCH_P, MC_PITCHRATE_*, MC_PR_INT_LIM,
  IMU_DGYRO_CUTOFF; the loop rate IMU_GYRO_RATEMAX);
- ArduSub, ArduCopter (or an ArduPilot log that does not say which) with ATC_ANG_PIT_P and
  ATC_RAT_PIT_P: ``ardupilot`` (ATC_ANG_PIT_P, ATC_RAT_PIT_*; the loop rate
  SCHED_LOOP_RATE);
- ArduPlane and anything else: no preset, and a one-line request for ``[controller]``.

The gains are the values in force when the loop first flies (the log's initial values when
it never does). No log auvid reads holds the fin's deflection per unit of command, so
``fin_per_command_deg`` is left out: the model's input is then the autopilot's normalised
command, which the choices say.

A user's config (``--config``) is merged over this one key by key
(:func:`auvid.config.merge.merge_config`): a partial config replaces only what it gives.
A ``[controller] fin_per_command_deg`` given so makes the logged command a fin: the log's
delta is scaled by it (the fin, rad), unless the config maps delta itself.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from auvid.config import SIGNALS, LogConfig
from auvid.config.logconfig import ConfigTable, parse_log_config
from auvid.config.merge import merge_config
from auvid.errors import LogError
from auvid.logs.autopilot import AutopilotIdentity, LogParameters, Timeline

if TYPE_CHECKING:
    from auvid.logs.flying import Flying

__all__ = [
    "PRESET_PARAMETERS",
    "SignalChoice",
    "ZeroConfig",
    "zero_config",
    "resolve_config",
    "read_mapped",
    "NO_FIN_SCALE",
]

#: the parameters each preset reads (the law's, and its loop rate's)
PRESET_PARAMETERS: dict[str, tuple[str, ...]] = {
    "ardupilot": (
        "ATC_ANG_PIT_P",
        "ATC_RAT_PIT_P",
        "ATC_RAT_PIT_I",
        "ATC_RAT_PIT_D",
        "ATC_RAT_PIT_FF",
        "ATC_RAT_PIT_IMAX",
        "ATC_RAT_PIT_FLTT",
        "ATC_RAT_PIT_FLTE",
        "ATC_RAT_PIT_FLTD",
        "SCHED_LOOP_RATE",
    ),
    "px4-mc": (
        "MC_PITCH_P",
        "MC_PITCHRATE_P",
        "MC_PITCHRATE_I",
        "MC_PITCHRATE_D",
        "MC_PITCHRATE_FF",
        "MC_PITCHRATE_K",
        "MC_PR_INT_LIM",
        "IMU_DGYRO_CUTOFF",
        "IMU_GYRO_RATEMAX",
    ),
    "px4-uuv": ("UUV_PITCH_P", "UUV_PITCH_D"),
}
NO_FIN_SCALE = (
    "not in the log: the model's input is the autopilot's normalised command (give "
    "[controller] fin_per_command_deg for fins in degrees)"
)


@dataclass(frozen=True)
class SignalChoice:
    """Where one signal is in the log: the ``[signals]`` table's value for it (a source, a
    transform, the scale to the config's unit), and the unit the log gave."""

    source: str
    unit: str
    transform: str | None = None
    scale: float = 1.0
    offset: float = 0.0

    def table(self) -> str | dict[str, Any]:
        if self.transform is None and self.scale == 1.0 and self.offset == 0.0:
            return self.source
        out: dict[str, Any] = {"source": self.source}
        if self.transform is not None:
            out["transform"] = self.transform
        if self.scale != 1.0:
            out["scale"] = self.scale
        if self.offset != 0.0:
            out["offset"] = self.offset
        return out


@dataclass(frozen=True)
class ZeroConfig:
    """What the log gives: the config ``table`` (TOML-shaped, unit rad), where each key
    came from (``choices``), the law's parameter names (for the flying spans' splits), and
    ``problem``: why no law could be chosen (None when one was)."""

    table: dict[str, Any]
    choices: dict[str, str]
    law_parameters: tuple[str, ...] = ()
    problem: str | None = None
    missing: dict[str, str] = field(default_factory=dict)


def _preset(
    identity: AutopilotIdentity, values: dict[str, float], source: str
) -> tuple[str | None, str]:
    """The preset for this autopilot and parameters (from the log's ``source`` records),
    and why (or why none)."""
    who = identity.autopilot
    if identity.is_px4:
        if identity.mav_type == 12 and "UUV_PITCH_P" in values:
            return "px4-uuv", "PX4 with MAV_TYPE 12 (submarine) and UUV_PITCH_P"
        if "MC_PITCH_P" in values:
            return "px4-mc", "PX4 with MC_PITCH_P"
        return None, (
            "a PX4 log without MC_PITCH_P or UUV_PITCH_P: auvid has no preset for its pitch "
            "law; give the law that flew in --config [controller]"
        )
    if who == "ArduPlane":
        return None, (
            "ArduPlane's pitch law (PTCH_RATE_*) has no auvid preset yet; give the law that "
            'flew in --config [controller] (type = "pid" or "statespace")'
        )
    if identity.is_ardupilot:
        if "ATC_ANG_PIT_P" in values and "ATC_RAT_PIT_P" in values:
            return "ardupilot", f"{who} with ATC_ANG_PIT_P and ATC_RAT_PIT_P"
        return None, (
            f"an {who} log without ATC_ANG_PIT_P and ATC_RAT_PIT_P (in its {source}): give "
            "the law that flew in --config [controller]"
        )
    return None, f"auvid has no law preset for {who}; give [controller] in --config"


def zero_config(
    name: str,
    identity: AutopilotIdentity | None,
    parameters: LogParameters | None,
    signals: dict[str, SignalChoice],
    timeline: Timeline | None,
    missing: dict[str, str],
) -> ZeroConfig:
    """The config of a log from its ``signals`` (those found; ``missing`` says why the others
    are not), identity and parameters (module docstring)."""
    choices: dict[str, str] = {}
    sig: dict[str, Any] = {"unit": "rad"}
    for s in SIGNALS:
        if s in signals:
            c = signals[s]
            sig[s] = c.table()
            choices[f"signals.{s}"] = f"{c.source} ({c.unit})"
    table: dict[str, Any] = {"name": name, "signals": sig}
    if identity is None or parameters is None:
        why = "the log holds no parameters to choose the law from; give [controller] in --config"
        return ZeroConfig(table, choices, (), why, dict(missing))
    # chosen by the names the log sets, numbers or not: a law parameter logged as NaN is
    # named as such below, not taken for a log without the law
    named = {**{c.name: c.value for c in parameters.nonfinite}, **parameters.initial}
    preset, why = _preset(identity, named, parameters.source or "parameters")
    choices["autopilot"] = identity.autopilot
    if preset is None:
        return ZeroConfig(table, choices, (), why, dict(missing))
    names = PRESET_PARAMETERS[preset]
    t_first = _first_flying(identity, parameters, timeline, names)
    values = parameters.initial if t_first is None else parameters.at(t_first)
    when = "initial values" if t_first is None else f"in force at {t_first:.1f} s"
    used = {k: values[k] for k in names if k in values}
    bad = parameters.nonfinite_at(
        [k for k in names if k not in used], math.inf if t_first is None else t_first
    )
    if bad is not None:  # not "missing": the log sets it, to a value no law flies
        why = (
            f"{bad.name} is {bad.value:g} in the log's parameters ({parameters.source} at "
            f"{bad.t_s:.1f} s): not a value the {preset} law can fly; give the value that flew "
            f'in --config [controller] (preset = "{preset}", params = FILE)'
        )
        return ZeroConfig(table, choices, (), why, dict(missing))
    table["controller"] = {"preset": preset, "params": used, "params_from": name}
    choices["controller.preset"] = why
    choices["controller.params"] = f"{parameters.source}: {', '.join(used)} ({when})"
    rate_param = {"ardupilot": "SCHED_LOOP_RATE", "px4-mc": "IMU_GYRO_RATEMAX"}.get(preset)
    if rate_param is not None:
        choices["controller.rate_hz"] = f"{parameters.source} {rate_param}"
    else:
        choices["controller.rate_hz"] = "the logged command's rate (px4-uuv)"
    choices["controller.fin_per_command_deg"] = NO_FIN_SCALE
    return ZeroConfig(table, choices, names, None, dict(missing))


def _first_flying(
    identity: AutopilotIdentity,
    parameters: LogParameters,
    timeline: Timeline | None,
    names: tuple[str, ...],
) -> float | None:
    """When the loop first flies (s on the log's time base), or None."""
    if timeline is None:
        return None
    spans = _flying(identity, parameters, timeline, names).spans
    return spans[0].start_s + timeline.start_s if spans else None


def _flying(
    identity: AutopilotIdentity | None,
    parameters: LogParameters | None,
    timeline: Timeline,
    names: tuple[str, ...],
) -> Flying:
    """The flying spans the timeline and parameters alone give (before any signal is read)."""
    from auvid.logs.flying import flying_spans
    from auvid.logs.rawlog import RawLog

    probe = RawLog("", "", {}, (), parameters=parameters, autopilot=identity, timeline=timeline)
    return flying_spans(probe, names)


def _fin_from_command(
    merged: dict[str, Any], own: dict[str, Any], user: dict[str, Any], choices: dict[str, str]
) -> None:
    """A user's ``fin_per_command_deg`` over the law the log flew makes the logged command a
    fin: the log's delta (its normalised command) is scaled by it, in place, so that delta
    is the fin in the config's unit (rad) and the law's output times its fin per command is
    that fin. Only where delta is still mapped as the log maps it (a delta the user mapped
    is taken as given), and the signals are the log's (same unit)."""
    ctl = merged.get("controller")
    sig = merged.get("signals")
    fpc = ctl.get("fin_per_command_deg") if isinstance(ctl, dict) else None
    if (
        not isinstance(fpc, int | float)
        or isinstance(fpc, bool)
        or not math.isfinite(fpc)
        or fpc == 0
        or not isinstance(sig, dict)
        or sig.get("unit") != own["signals"].get("unit")
        or "delta" not in own["signals"]
    ):
        return
    mine = own["signals"]["delta"]
    user_sig = user.get("signals")
    if isinstance(user_sig, dict) and "delta" in user_sig and user_sig["delta"] != mine:
        return
    spec = {"source": mine} if isinstance(mine, str) else dict(mine)
    spec["scale"] = float(spec.get("scale", 1.0)) * math.radians(float(fpc))
    sig["delta"] = spec
    was = choices.get("signals.delta", spec["source"])
    choices["signals.delta"] = f"{was} times fin_per_command_deg = {float(fpc):g} (the fin, rad)"


def resolve_config(
    path: Path, zero: ZeroConfig, config: LogConfig | ConfigTable | None, partial: bool
) -> tuple[LogConfig | None, str, dict[str, str]]:
    """The config to read with: the log's own (``config`` None), or ``config`` merged over it
    key by key (a LogConfig parsed from a file carries its table; one built in code is used
    as it is). Returns it, which config that was in words, and the choices (the user's keys
    named as theirs). A log whose law cannot be chosen is refused when no user config gives
    one (for ``partial``, the config is then None)."""
    choices = dict(zero.choices)
    if isinstance(config, LogConfig) and config.given is None:
        return config, config.source, {}
    if config is None:
        if zero.problem is not None:
            if partial:
                return None, "none", choices
            raise LogError(f"{path}: {zero.problem}")
        cfg = parse_log_config(zero.table, f"{path} (its own config)")
        return replace(cfg, source=f"chosen from {path.name}"), f"chosen from {path.name}", choices
    given = config.given if isinstance(config, LogConfig) else config
    assert given is not None
    merged = merge_config(zero.table, given.data)
    for key, value in given.data.items():
        if isinstance(value, dict):
            for k in value:
                choices[f"{key}.{k}"] = given.source
        else:
            choices[key] = given.source
    if "controller" not in merged:
        if partial:
            return None, "none", choices
        raise LogError(f"{path}: {zero.problem}")
    _fin_from_command(merged, zero.table, given.data, choices)
    cfg = parse_log_config(merged, given.source, given.base_dir)
    used = f"{given.source} over the config chosen from {path.name}"
    return replace(cfg, source=used), used, choices


def not_flown(
    path: Path,
    cfg: LogConfig,
    identity: AutopilotIdentity | None,
    parameters: LogParameters | None,
    timeline: Timeline | None,
) -> str | None:
    """The refusal a fit of this log ends in for want of a flight (never armed, never in a
    mode that closes the pitch loop), to give before a signal it lacks: no signal would
    make it fit. None where the loop flies, the log does not tell when, or the config fits
    the whole log (``[fit] gating = false``)."""
    if timeline is None or not cfg.fit.gating:
        return None
    from auvid.logs.flying import NEEDS, law_parameter_names

    flying = _flying(identity, parameters, timeline, law_parameter_names(cfg.controller))
    if flying.spans or not flying.told or flying.why is None:
        return None
    return f"{path}: {flying.why}; {NEEDS}"


def read_mapped(
    path: Path,
    cfg: LogConfig,
    missing: dict[str, str],
    partial: bool,
    read: Callable[[str, Any], Any],
    first: Callable[[], str | None] = lambda: None,
) -> tuple[dict[str, Any], dict[str, str]]:
    """Each signal ``cfg`` maps, read by ``read(name, spec)`` (a LogError where it cannot
    be), and what is missing (name -> why). A signal the log lacks and no config maps is
    missing for ``missing[name]``. Without ``partial`` (a fit) the first one missing is
    refused, naming the file, unless ``first()`` gives a refusal that no signal would
    lift (:func:`not_flown`); with it (inspect) each is noted and the rest read."""
    signals: dict[str, Any] = {}
    missing_out: dict[str, str] = {}
    for s, spec in cfg.signals.mapped().items():
        try:
            if ":" not in spec.source and s in missing:  # not in the log, and not mapped
                raise LogError(f"{path}: {s}: {missing[s]}")
            signals[s] = read(s, spec)
        except LogError as e:
            if not partial:
                before = first()
                if before is not None:
                    raise LogError(before) from None
                msg = str(e)
                raise LogError(msg if msg.startswith(str(path)) else f"{path}: {msg}") from None
            missing_out[s] = missing[s] if ":" not in spec.source and s in missing else str(e)
    return signals, missing_out
