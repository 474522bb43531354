"""Log configs: where each signal is in a log, the controller that flew, and the settings of
conditioning, fit and design. TOML (or an MCAP ``auvid`` metadata record) -> frozen
dataclasses, every key validated; all keys are documented in ``configs/README.md``.

The settings dataclasses (:class:`FitSettings`, :class:`DesignSettings`,
:class:`ConditioningConfig`) check their own values, so a bad value is refused the same way
from a file, the command line or Python; their errors name the parameter as spelt here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from auvid.config.bounds import check
from auvid.config.validate import (
    boolean,
    check_keys,
    integer,
    number,
    optional_number,
    read_toml,
    settings,
    string,
    table,
)
from auvid.controller import Controller
from auvid.errors import ConfigError, DesignError, FitError

__all__ = [
    "SIGNALS",
    "SignalSpec",
    "SignalsConfig",
    "ConditioningConfig",
    "FitSettings",
    "DesignSettings",
    "LogConfig",
    "parse_log_config",
    "load_log_config",
]

SIGNALS = ("theta", "q", "delta", "theta_r")
TRANSFORMS = ("pitch_from_quaternion",)


@dataclass(frozen=True)
class SignalSpec:
    """Where one signal is: ``source`` is a CSV column or an MCAP ``topic:field.path``.

    The value read is ``scale * transform(raw) + offset``, in the config's ``unit``.
    """

    source: str
    transform: str | None = None
    scale: float = 1.0
    offset: float = 0.0

    @property
    def topic(self) -> str:
        return self.source.split(":", 1)[0]

    @property
    def field_path(self) -> str:
        return self.source.split(":", 1)[1] if ":" in self.source else ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "transform": self.transform,
            "scale": self.scale,
            "offset": self.offset,
        }


@dataclass(frozen=True)
class SignalsConfig:
    """``[signals]``: unit of theta, delta, theta_r ("deg" or "rad"; q in unit/s) and sources."""

    unit: str = "deg"
    time: str = "t"
    theta: SignalSpec = field(default_factory=lambda: SignalSpec("theta"))
    q: SignalSpec = field(default_factory=lambda: SignalSpec("q"))
    delta: SignalSpec = field(default_factory=lambda: SignalSpec("delta"))
    theta_r: SignalSpec = field(default_factory=lambda: SignalSpec("theta_r"))

    def spec(self, name: str) -> SignalSpec:
        spec: SignalSpec = getattr(self, name)
        return spec

    def to_dict(self) -> dict[str, Any]:
        return {
            "unit": self.unit,
            "time": self.time,
            **{s: self.spec(s).to_dict() for s in SIGNALS},
        }


def _as_dict(obj: Any) -> dict[str, Any]:
    return {k.name: getattr(obj, k.name) for k in fields(obj)}


@dataclass(frozen=True)
class ConditioningConfig:
    """``[conditioning]``: the uniform grid and the window.

    ``rate_hz`` None: the rate of theta. ``start_s``/``end_s``: the window, s from the start of
    the log. ``max_gap_s``: longest run of missing/NaN samples that is filled by
    interpolation; longer gaps are refused.
    """

    rate_hz: float | None = None
    start_s: float | None = None
    end_s: float | None = None
    max_gap_s: float = 0.5

    def __post_init__(self) -> None:
        if self.rate_hz is not None:
            check("rate_hz", self.rate_hz)
        check("max_gap_s", self.max_gap_s)
        for key in ("start_s", "end_s"):
            if getattr(self, key) is not None:
                check(key, getattr(self, key))
        if self.start_s is not None and self.end_s is not None and self.end_s <= self.start_s:
            raise ConfigError.bad_value("end_s", self.end_s, "must be after start_s")

    def to_dict(self) -> dict[str, Any]:
        return _as_dict(self)


@dataclass(frozen=True)
class FitSettings:
    """``[fit]``: ``tau_s`` weights q_rms in J (s); ``starts``: starting points of each search;
    ``validate``: held-out final fraction; ``estimate_trim``: also fit a constant fin offset."""

    tau_s: float = 1.0
    starts: int = 3
    validate: float = 0.0
    estimate_trim: bool = False

    def __post_init__(self) -> None:
        check("tau_s", self.tau_s, error=FitError)
        if isinstance(self.starts, bool) or not isinstance(self.starts, int):
            raise FitError.bad_value("starts", self.starts, "give a whole number >= 1")
        check("starts", self.starts, error=FitError)
        if (
            isinstance(self.validate, bool)
            or not isinstance(self.validate, int | float)
            or not (math.isfinite(self.validate) and 0 <= self.validate < 0.9)
        ):
            raise FitError.bad_value(
                "validate", self.validate, "give the held-out fraction, 0 <= v < 0.9 (e.g. 0.3)"
            )
        if not isinstance(self.estimate_trim, bool):
            raise FitError.bad_value("estimate_trim", self.estimate_trim, "must be true or false")

    def to_dict(self) -> dict[str, Any]:
        return _as_dict(self)


@dataclass(frozen=True)
class DesignSettings:
    """``[design]``: ``f0_hz`` (closed-loop natural frequency), ``damping`` D, ``safety``
    factor >= 1 on gamma_p, gamma_d of (23)."""

    f0_hz: float = 0.5
    damping: float = 1 / math.sqrt(2)
    safety: float = 1.0

    def __post_init__(self) -> None:
        for key in ("f0_hz", "damping", "safety"):
            check(key, getattr(self, key), error=DesignError)

    @property
    def w0(self) -> float:
        """The closed-loop natural frequency, rad/s."""
        return 2.0 * math.pi * self.f0_hz

    def to_dict(self) -> dict[str, Any]:
        return _as_dict(self)


@dataclass(frozen=True)
class LogConfig:
    """One log configuration: a vehicle configuration and how its logs are laid out."""

    name: str = "log"
    signals: SignalsConfig = field(default_factory=SignalsConfig)
    controller: Controller = field(default_factory=Controller)
    conditioning: ConditioningConfig = field(default_factory=ConditioningConfig)
    fit: FitSettings = field(default_factory=FitSettings)
    design: DesignSettings = field(default_factory=DesignSettings)
    logs: tuple[str, ...] = ()
    source: str = "defaults"

    def to_dict(self) -> dict[str, Any]:
        """The config as the tables of its file (parse_log_config reads it back; unset
        optional keys are left out, as TOML has no null)."""
        return _drop_none(
            {
                "name": self.name,
                "signals": self.signals.to_dict(),
                "controller": self.controller.to_dict(),
                "conditioning": self.conditioning.to_dict(),
                "fit": self.fit.to_dict(),
                "design": self.design.to_dict(),
                "logs": list(self.logs),
            }
        )


def _drop_none(d: dict[str, Any]) -> dict[str, Any]:
    return {k: _drop_none(v) if isinstance(v, dict) else v for k, v in d.items() if v is not None}


TOP_KEYS = ("name", "logs", "signals", "controller", "conditioning", "fit", "design")
CONTROLLER_KEYS = ("type", "kp", "kd", "ki", "fin_limit_deg", "anti_windup")


def _signal(where: str, key: str, value: Any) -> SignalSpec:
    if isinstance(value, str):
        return SignalSpec(source=string(where, key, value))
    if isinstance(value, dict):
        w = f"{where}.{key}"
        check_keys(w, value, ("source", "transform", "scale", "offset"))
        if "source" not in value:
            raise ConfigError(f"{w}: missing 'source' (a column or 'topic:field.path')")
        tr = value.get("transform")
        if tr is not None and tr not in TRANSFORMS:
            raise ConfigError(f"{w}: transform {tr!r} is not known; use one of {TRANSFORMS}")
        scale = number(w, "scale", value.get("scale", 1.0))
        if scale == 0:
            raise ConfigError(f"{w}: scale = 0 would erase the signal")
        return SignalSpec(
            source=string(w, "source", value["source"]),
            transform=tr,
            scale=check("scale", scale, where=w),
            offset=check("offset", number(w, "offset", value.get("offset", 0.0)), where=w),
        )
    raise ConfigError(f"{where}: {key} = {value!r} must be a string or a table with 'source'")


def _signals(where: str, sig: dict[str, Any]) -> SignalsConfig:
    check_keys(where, sig, ("unit", "time", *SIGNALS))
    unit = sig.get("unit", "deg")
    if unit not in ("deg", "rad"):
        raise ConfigError(f'{where}: unit = {unit!r}; use "deg" or "rad"')
    return SignalsConfig(
        unit=unit,
        time=string(where, "time", sig.get("time", "t")),
        **{s: _signal(where, s, sig.get(s, s)) for s in SIGNALS},
    )


def parse_controller(where: str, ctl: dict[str, Any]) -> Controller:
    """``[controller]`` -> :class:`Controller`; the fin limit is converted to radians here."""
    check_keys(where, ctl, CONTROLLER_KEYS)
    ctype = ctl.get("type", "pid")
    if ctype not in ("pid", "none"):
        raise ConfigError(f'{where}: type = {ctype!r}; use "pid" (closed loop) or "none"')
    if ctype == "pid" and not any(k in ctl for k in ("kp", "kd", "ki")):
        raise ConfigError(
            f'{where}: give the gains that flew (kp, kd, ki), or type = "none" for an open-loop log'
        )
    lim = optional_number(where, "fin_limit_deg", ctl.get("fin_limit_deg"))
    if lim is not None:
        check("fin_limit_deg", lim, where=where)
    gains = {
        k: check(k, number(where, k, ctl.get(k, 0.0)), where=where) for k in ("kp", "kd", "ki")
    }
    return Controller(
        kp=gains["kp"],
        kd=gains["kd"],
        ki=gains["ki"],
        closed_loop=ctype == "pid",
        fin_limit_rad=None if lim is None else math.radians(lim),
        anti_windup=boolean(where, "anti_windup", ctl.get("anti_windup", False)),
    )


def _numbers(where: str, t: dict[str, Any], cls: type) -> dict[str, Any]:
    """The keys of a table of numbers, each checked, as keyword arguments for ``cls``."""
    check_keys(where, t, [f.name for f in fields(cls)])
    return {k: number(where, k, v) for k, v in t.items()}


def parse_fit_settings(where: str, t: dict[str, Any]) -> FitSettings:
    check_keys(where, t, [f.name for f in fields(FitSettings)])
    kw: dict[str, Any] = {}
    if "tau_s" in t:
        kw["tau_s"] = number(where, "tau_s", t["tau_s"])
    if "starts" in t:
        kw["starts"] = integer(where, "starts", t["starts"])
    if "validate" in t:
        kw["validate"] = number(where, "validate", t["validate"])
    if "estimate_trim" in t:
        kw["estimate_trim"] = boolean(where, "estimate_trim", t["estimate_trim"])
    return settings(where, FitSettings, kw)


def parse_design_settings(where: str, t: dict[str, Any]) -> DesignSettings:
    return settings(where, DesignSettings, _numbers(where, t, DesignSettings))


def parse_log_config(data: dict[str, Any], source: str, base_dir: Path | None = None) -> LogConfig:
    """Validate a parsed log config (from TOML or an MCAP ``auvid`` metadata record).

    ``logs`` paths are taken relative to ``base_dir`` (the config file's folder).
    """
    w = source
    if not isinstance(data, dict):
        raise ConfigError(f"{w}: a log config must be a table of tables")
    check_keys(w, data, TOP_KEYS)
    name = string(w, "name", data.get("name", Path(source).stem))
    raw_logs = data.get("logs", [])
    if isinstance(raw_logs, str):
        raw_logs = [raw_logs]
    if not isinstance(raw_logs, list) or not all(isinstance(x, str) for x in raw_logs):
        raise ConfigError(f"{w}: logs = {raw_logs!r} must be a list of file paths")
    logs = tuple(str(base_dir / x) if base_dir else x for x in raw_logs)
    cond = settings(
        f"{w} [conditioning]",
        ConditioningConfig,
        _numbers(f"{w} [conditioning]", table(w, data, "conditioning"), ConditioningConfig),
    )
    return LogConfig(
        name=name,
        signals=_signals(f"{w} [signals]", table(w, data, "signals")),
        controller=parse_controller(f"{w} [controller]", table(w, data, "controller")),
        conditioning=cond,
        fit=parse_fit_settings(f"{w} [fit]", table(w, data, "fit")),
        design=parse_design_settings(f"{w} [design]", table(w, data, "design")),
        logs=logs,
        source=source,
    )


def load_log_config(path: str | Path) -> LogConfig:
    """Read and validate a log config TOML file."""
    return parse_log_config(read_toml(path), str(path), Path(path).parent)
