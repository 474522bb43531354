"""TOML configuration -> frozen dataclasses, every key validated.

Two kinds of file live in ``configs/``:

* a **log config** (:class:`LogConfig`): where each signal is in a log, the controller that flew,
  conditioning, fit and design settings. All keys are documented in ``configs/README.md``.
* a **vehicle file** (:class:`auvid.models.VehicleParameters`) under ``[vehicle]``.

An unknown or misspelt key is an error that names it and the nearest valid key.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from auvid.errors import ConfigError
from auvid.models import VehicleParameters

__all__ = [
    "SignalSpec",
    "SignalsConfig",
    "ControllerConfig",
    "ConditioningConfig",
    "FitSettings",
    "DesignSettings",
    "LogConfig",
    "parse_log_config",
    "load_log_config",
    "load_vehicle",
    "read_toml",
]

SIGNALS = ("theta", "q", "delta", "theta_r")
TRANSFORMS = ("pitch_from_quaternion",)


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file, turning every failure into a one-line :class:`ConfigError`."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: no such file; check the path")
    try:
        with p.open("rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{p}: not valid TOML ({e}); fix the syntax at that line") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"{p}: cannot be read ({e})") from None


def _check_keys(where: str, table: dict[str, Any], allowed: tuple[str, ...] | list[str]) -> None:
    for key in table:
        if key not in allowed:
            near = difflib.get_close_matches(key, allowed, n=1, cutoff=0.5)
            hint = f"; did you mean {near[0]!r}?" if near else f"; valid keys: {', '.join(allowed)}"
            raise ConfigError(f"{where}: unknown key {key!r}{hint}")


def _number(where: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{where}: {key} = {value!r} must be a number")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{where}: {key} = {value!r} must be finite")
    return v


def _boolean(where: str, key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{where}: {key} = {value!r} must be true or false")
    return value


def _string(where: str, key: str, value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{where}: {key} = {value!r} must be a non-empty string")
    return value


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


def _signal(where: str, key: str, value: Any) -> SignalSpec:
    if isinstance(value, str):
        return SignalSpec(source=_string(where, key, value))
    if isinstance(value, dict):
        w = f"{where}.{key}"
        _check_keys(w, value, ("source", "transform", "scale", "offset"))
        if "source" not in value:
            raise ConfigError(f"{w}: missing 'source' (a column or 'topic:field.path')")
        tr = value.get("transform")
        if tr is not None and tr not in TRANSFORMS:
            raise ConfigError(f"{w}: transform {tr!r} is not known; use one of {TRANSFORMS}")
        scale = _number(w, "scale", value.get("scale", 1.0))
        if scale == 0:
            raise ConfigError(f"{w}: scale = 0 would erase the signal")
        return SignalSpec(
            source=_string(w, "source", value["source"]),
            transform=tr,
            scale=scale,
            offset=_number(w, "offset", value.get("offset", 0.0)),
        )
    raise ConfigError(f"{where}: {key} = {value!r} must be a string or a table with 'source'")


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


@dataclass(frozen=True)
class ControllerConfig:
    """``[controller]``: the controller that flew (Figure 9).

    delta = -(kp (theta - theta_r) + kd q + ki int(theta - theta_r) dt), rad/rad, s, 1/s.
    ``type = "none"`` marks an open-loop log: the logged delta drives the model.
    ``fin_limit_deg``: fin saturation, simulated when set; ``anti_windup``: the integrator
    holds while the fin is saturated.
    """

    type: str = "pid"
    kp: float = 0.0
    kd: float = 0.0
    ki: float = 0.0
    fin_limit_deg: float | None = None
    anti_windup: bool = False

    @property
    def closed_loop(self) -> bool:
        return self.type == "pid"

    def to_dict(self) -> dict[str, Any]:
        return {k.name: getattr(self, k.name) for k in fields(self)}


@dataclass(frozen=True)
class ConditioningConfig:
    """``[conditioning]``: the uniform grid and the window.

    ``rate_hz`` None: the rate of theta. ``max_gap_s``: longest run of missing/NaN samples that
    is filled by interpolation; longer gaps are refused.
    """

    rate_hz: float | None = None
    start_s: float | None = None
    end_s: float | None = None
    max_gap_s: float = 0.5

    def to_dict(self) -> dict[str, Any]:
        return {k.name: getattr(self, k.name) for k in fields(self)}


@dataclass(frozen=True)
class FitSettings:
    """``[fit]``: tau_s weights q_rms in J; starts: third-order starting points; validate:
    held-out fraction; estimate_trim: also fit a constant fin offset."""

    tau_s: float = 1.0
    starts: int = 3
    validate: float = 0.0
    estimate_trim: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {k.name: getattr(self, k.name) for k in fields(self)}


@dataclass(frozen=True)
class DesignSettings:
    """``[design]``: f0_hz (closed-loop natural frequency), damping D, safety factor."""

    f0_hz: float = 0.5
    damping: float = 1 / math.sqrt(2)
    safety: float = 1.0

    def to_dict(self) -> dict[str, Any]:
        return {k.name: getattr(self, k.name) for k in fields(self)}


@dataclass(frozen=True)
class LogConfig:
    """One log configuration: a vehicle configuration and how its logs are laid out."""

    name: str = "log"
    signals: SignalsConfig = field(default_factory=SignalsConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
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


def _table(where: str, data: dict[str, Any], key: str) -> dict[str, Any]:
    t = data.get(key, {})
    if not isinstance(t, dict):
        raise ConfigError(f"{where}: [{key}] must be a table")
    return t


def _numbers(where: str, t: dict[str, Any], cls: type, optional: tuple[str, ...] = ()) -> Any:
    names = [f.name for f in fields(cls)]
    _check_keys(where, t, names)
    kw: dict[str, Any] = {}
    for k, v in t.items():
        kw[k] = None if (k in optional and v is None) else _number(where, k, v)
    return cls(**kw)


def parse_log_config(data: dict[str, Any], source: str, base_dir: Path | None = None) -> LogConfig:
    """Validate a parsed log config (from TOML or an MCAP ``auvid`` metadata record).

    ``logs`` paths are taken relative to ``base_dir`` (the config file's folder).
    """
    w = source
    _check_keys(w, data, TOP_KEYS)
    name = _string(w, "name", data.get("name", Path(source).stem))
    raw_logs = data.get("logs", [])
    if isinstance(raw_logs, str):
        raw_logs = [raw_logs]
    if not isinstance(raw_logs, list) or not all(isinstance(x, str) for x in raw_logs):
        raise ConfigError(f"{w}: logs = {raw_logs!r} must be a list of file paths")
    logs = tuple(str((base_dir or Path(".")) / x) if base_dir else x for x in raw_logs)

    sig = _table(w, data, "signals")
    _check_keys(f"{w} [signals]", sig, ("unit", "time", *SIGNALS))
    unit = sig.get("unit", "deg")
    if unit not in ("deg", "rad"):
        raise ConfigError(f'{w} [signals]: unit = {unit!r}; use "deg" or "rad"')
    signals = SignalsConfig(
        unit=unit,
        time=_string(f"{w} [signals]", "time", sig.get("time", "t")),
        **{s: _signal(f"{w} [signals]", s, sig.get(s, s)) for s in SIGNALS},
    )

    ctl = _table(w, data, "controller")
    wc = f"{w} [controller]"
    _check_keys(wc, ctl, [f.name for f in fields(ControllerConfig)])
    ctype = ctl.get("type", "pid")
    if ctype not in ("pid", "none"):
        raise ConfigError(f'{wc}: type = {ctype!r}; use "pid" (closed loop) or "none"')
    if ctype == "pid" and not any(k in ctl for k in ("kp", "kd", "ki")):
        raise ConfigError(
            f'{wc}: give the gains that flew (kp, kd, ki), or type = "none" for an open-loop log'
        )
    lim = ctl.get("fin_limit_deg")
    if lim is not None and _number(wc, "fin_limit_deg", lim) <= 0:
        raise ConfigError(f"{wc}: fin_limit_deg = {lim} must be > 0")
    controller = ControllerConfig(
        type=ctype,
        kp=_number(wc, "kp", ctl.get("kp", 0.0)),
        kd=_number(wc, "kd", ctl.get("kd", 0.0)),
        ki=_number(wc, "ki", ctl.get("ki", 0.0)),
        fin_limit_deg=None if lim is None else float(lim),
        anti_windup=_boolean(wc, "anti_windup", ctl.get("anti_windup", False)),
    )

    cond = _numbers(f"{w} [conditioning]", _table(w, data, "conditioning"), ConditioningConfig)
    if cond.rate_hz is not None and cond.rate_hz <= 0:
        raise ConfigError(f"{w} [conditioning]: rate_hz = {cond.rate_hz} must be > 0")
    if cond.start_s is not None and cond.end_s is not None and cond.end_s <= cond.start_s:
        raise ConfigError(f"{w} [conditioning]: end_s = {cond.end_s} must be after start_s")
    fit_t = _table(w, data, "fit")
    _check_keys(f"{w} [fit]", fit_t, [f.name for f in fields(FitSettings)])
    fit = FitSettings(
        tau_s=_number(f"{w} [fit]", "tau_s", fit_t.get("tau_s", 1.0)),
        starts=int(_number(f"{w} [fit]", "starts", fit_t.get("starts", 3))),
        validate=_number(f"{w} [fit]", "validate", fit_t.get("validate", 0.0)),
        estimate_trim=_boolean(f"{w} [fit]", "estimate_trim", fit_t.get("estimate_trim", False)),
    )
    if fit.tau_s < 0 or fit.starts < 1 or not 0 <= fit.validate < 0.9:
        raise ConfigError(
            f"{w} [fit]: need tau_s >= 0, starts >= 1 and 0 <= validate < 0.9; got "
            f"{fit.tau_s}, {fit.starts}, {fit.validate}"
        )
    des = _numbers(f"{w} [design]", _table(w, data, "design"), DesignSettings)
    return LogConfig(
        name=name,
        signals=signals,
        controller=controller,
        conditioning=cond,
        fit=fit,
        design=des,
        logs=logs,
        source=source,
    )


def load_log_config(path: str | Path) -> LogConfig:
    """Read and validate a log config TOML file."""
    return parse_log_config(read_toml(path), str(path), Path(path).parent)


def load_vehicle(path: str | Path) -> tuple[str, VehicleParameters]:
    """Read ``[vehicle]`` of a vehicle file; returns (name, parameters)."""
    data = read_toml(path)
    _check_keys(str(path), data, ("name", "vehicle"))
    if "vehicle" not in data or not isinstance(data["vehicle"], dict):
        raise ConfigError(f"{path}: missing the [vehicle] table of physical parameters")
    t = data["vehicle"]
    names = [f.name for f in fields(VehicleParameters)]
    _check_keys(f"{path} [vehicle]", t, names)
    missing = [n for n in names if n not in t]
    if missing:
        raise ConfigError(f"{path} [vehicle]: missing {', '.join(missing)}")
    try:
        vp = VehicleParameters(**{k: _number(f"{path} [vehicle]", k, t[k]) for k in names})
    except ConfigError:
        raise
    except Exception as e:  # ModelError from validation
        raise ConfigError(f"{path} [vehicle]: {e}") from None
    return str(data.get("name", Path(path).stem)), vp
