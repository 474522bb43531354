"""The controller that flew (Figure 9): one type from the config file to the simulation.

    delta = -(kp (theta - theta_r) + kd q + ki int(theta - theta_r) dt)

Gains in rad/rad (kp), s (kd), 1/s (ki). Inside auvid angles are radians; the config file
gives the fin limit in degrees, and :meth:`Controller.to_dict` writes it back that way.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

__all__ = ["Controller", "MAX_DELAY_SAMPLES", "check_delay"]

# The longest loop delay, in controller samples, that auvid models (a state each).
MAX_DELAY_SAMPLES = 25


def check_delay(delay_s: float, rate_hz: float) -> None:
    """Refuse a loop delay of more than :data:`MAX_DELAY_SAMPLES` controller samples (a
    DesignError naming ``delay_s``): each sample of delay is a state of the sampled loop."""
    from auvid.errors import DesignError

    if delay_s * rate_hz > MAX_DELAY_SAMPLES + 1e-9:
        raise DesignError.bad_value(
            "delay_s",
            delay_s,
            f"at most {MAX_DELAY_SAMPLES} samples of the {rate_hz:g} Hz controller "
            f"({MAX_DELAY_SAMPLES / rate_hz:g} s); is it in ms?",
        )


@dataclass(frozen=True)
class Controller:
    """PID gains of the flight controller, or an open loop (``closed_loop=False``: the logged
    delta drives the model). ``fin_limit_rad``: fin saturation, simulated when set;
    ``anti_windup``: the integrator holds while the fin is saturated.

    ``sampled``: a digital autopilot that runs at the log's samples: the fin it commands from
    sample k's theta, q and theta_r is held until the next command, and reaches the fin
    ``delay_samples`` samples later (the integrator sums h e[k], the law using its sum up to
    the previous sample). Without it the law acts continuously, as in the paper's Figure 9.
    """

    kp: float = 0.0
    kd: float = 0.0
    ki: float = 0.0
    closed_loop: bool = True
    fin_limit_rad: float | None = None
    anti_windup: bool = False
    sampled: bool = False
    delay_samples: int = 0

    def __post_init__(self) -> None:
        """Gains and fin limit inside what a pitch loop can be (:mod:`auvid.config.bounds`):
        a NaN or a negative fin limit from a script is refused here, not deep in a fit."""
        from auvid.config.bounds import check
        from auvid.errors import ConfigError

        for k in ("closed_loop", "anti_windup", "sampled"):
            if not isinstance(getattr(self, k), bool):
                raise ConfigError.bad_value(k, getattr(self, k), "give true or false")
        if isinstance(self.delay_samples, numbers.Integral) and not isinstance(
            self.delay_samples, bool
        ):
            object.__setattr__(self, "delay_samples", int(self.delay_samples))  # numpy ints
        if self.fin_limit_rad is not None and (
            isinstance(self.fin_limit_rad, bool) or not isinstance(self.fin_limit_rad, numbers.Real)
        ):
            raise ConfigError.bad_value("fin_limit_rad", self.fin_limit_rad, "give a number (rad)")
        for k in ("kp", "kd", "ki"):
            check(k, getattr(self, k), error=ConfigError)
        if self.fin_limit_rad is not None:
            check("fin_limit_deg", math.degrees(self.fin_limit_rad), error=ConfigError)
        d = self.delay_samples
        if isinstance(d, bool) or not isinstance(d, int) or not 0 <= d <= MAX_DELAY_SAMPLES:
            raise ConfigError.bad_value(
                "delay_samples", d, f"give a whole number of samples, 0 to {MAX_DELAY_SAMPLES}"
            )
        if self.sampled and not self.closed_loop:
            raise ConfigError(
                'sampled = true with type = "none": an open-loop log has no autopilot law to '
                "sample; drop sampled and delay_samples"
            )
        if d and not self.sampled:
            raise ConfigError.bad_value(
                "delay_samples", d, "a delay in samples needs sampled = true (a digital loop)"
            )
        if self.sampled and self.fin_limit_rad is not None:
            raise ConfigError(
                "sampled = true with fin_limit_deg: a saturating digital loop is "
                "not simulated yet; fit a part of the log within the fin limit "
                "([conditioning] start_s, end_s) without fin_limit_deg"
            )

    @property
    def has_gains(self) -> bool:
        """Whether the loop is closed by anything: a closed loop with every gain 0 is not."""
        return bool(self.kp or self.kd or self.ki)

    @property
    def type(self) -> str:
        """The config file's ``type``: "pid" (closed loop) or "none" (open loop)."""
        return "pid" if self.closed_loop else "none"

    @property
    def fin_limit_deg(self) -> float | None:
        """The limit in degrees, rounded to 12 digits so that a config's 25 deg reads back as 25
        (degrees -> radians -> degrees is not exact in floating point)."""
        if self.fin_limit_rad is None:
            return None
        return float(f"{math.degrees(self.fin_limit_rad):.12g}")

    def to_dict(self) -> dict[str, Any]:
        """The ``[controller]`` table (fin limit in degrees, as in the file)."""
        return {
            "type": self.type,
            "kp": self.kp,
            "kd": self.kd,
            "ki": self.ki,
            "fin_limit_deg": self.fin_limit_deg,
            "anti_windup": self.anti_windup,
            "sampled": self.sampled,
            "delay_samples": self.delay_samples,
        }
