"""Does the logged fin follow the configured controller's law?

The closed-loop fit flies the model under ``[controller]``'s law (:mod:`auvid.control`: the
paper's PID delta = -(kp (theta - theta_r) + kd q + ki int(theta - theta_r) dt), a digital
autopilot, any discrete state space). When the logged fin does not
obey that law on the logged signals (wrong gains or signs, an unstated fin limit, a digital
autopilot that acts a sample late), both models absorb the difference as dynamics and come
out biased, with a small J and small standard errors. The logged signals tell: this module
compares the logged fin with the law computed from the logged theta, q and theta_r, at the
lag the config states and at every other lag up to a little beyond what auvid models.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auvid.control.law import MAX_DELAY_SAMPLES, Law
from auvid.identify.lawresidual import LAW_HOLDS, NOISE_TIMES, residual, white_level
from auvid.identify.lawrun import delay_in_whole_samples, law_commands
from auvid.identify.result import Flag
from auvid.identify.signcheck import sign_hint
from auvid.logs import FlightLog

__all__ = ["LawCheck", "law_check", "law_flags", "law_settings"]

Array = np.ndarray

# A lag is the explanation when it cuts the mismatch by a quarter or more (the stated lag is
# the best by far on a correct config: the mismatch is then the white noise, larger at every
# other lag).
LAG_GAIN = 0.75
# Beyond this share the law explains too little for the closed-loop fit to mean anything.
LAW_FAILS = 0.5
# Lags tried: every delay auvid can model, and two beyond it (to say when a log's is more).
MAX_LAG = MAX_DELAY_SAMPLES + 2


@dataclass(frozen=True)
class LawCheck:
    """RMS mismatch (deg) between the logged fin and the law, per lag in samples (the fin
    that many samples after the law's sample); the lag the config states; the fin's RMS
    motion (deg); the mismatch's white-noise level at the stated lag (deg); samples."""

    mismatch_deg: dict[int, float]
    stated: int
    fin_rms_deg: float
    noise_deg: float
    samples: int

    @property
    def best_lag(self) -> int:
        return min(self.mismatch_deg, key=lambda k: self.mismatch_deg[k])

    @property
    def holds(self) -> bool:
        r0 = self.mismatch_deg[self.stated]
        return r0 <= LAW_HOLDS * self.fin_rms_deg or r0 <= NOISE_TIMES * self.noise_deg


def _fin(v_deg: float, command: bool) -> str:
    """A fin motion in deg as a message gives it: in the command's own units where delta is
    the autopilot's command (deg there are the command times 57.3)."""
    return f"{math.radians(v_deg):.3g} command units" if command else f"{v_deg:.3g} deg"


def law_settings(law: Law) -> str:
    """The settings of ``law`` a user would check, as their file names them: a PID's
    ``[controller] kp, kd, ki``, an autopilot preset's own parameters (``ATC_RAT_PIT_P``,
    ...) and the file they came from, a state space's matrices."""
    from auvid.logs.flying import law_parameter_names

    names = law_parameter_names(law)
    if names:
        src = getattr(law, "params_file", None)
        where = f" in {src}" if src else " (the log's parameters, or [controller] params)"
        return f"the {law.type} law's parameters {', '.join(names)}{where}"
    if law.type == "pid":
        return "[controller] kp, kd, ki (signs: delta = -(kp e + kd q))"
    return f"[controller]'s {law.type} law (its A, B, C, D and rate_hz)"


def law_check(log: FlightLog, ctl: Law) -> LawCheck | None:
    """The comparison on one closed-loop log; None for an open loop, a log without theta_r,
    or a fin that hardly moved."""
    if not ctl.closed_loop or log.theta_r is None or log.n < 20:
        return None
    law = law_commands(log, ctl)
    fin = log.delta
    fin_rms = float(np.std(fin))
    if not math.isfinite(fin_rms) or fin_rms < 1e-6:
        return None
    lim = ctl.fin_bound_rad
    mismatch: dict[int, float] = {}
    noise = 0.0
    stated = delay_in_whole_samples(ctl, 1.0 / log.rate_hz)
    # every lag that leaves at least half the log (and 20 samples) to compare
    longest = min(MAX_LAG, log.n - max(20, log.n // 2))
    if stated > longest:
        return None
    for lag in range(longest + 1):
        r = residual(law, fin, lag, lim)
        mismatch[lag] = float(np.sqrt(np.mean(r**2)))
        if lag == stated:
            noise = white_level(r)
    deg = math.degrees(1.0)
    return LawCheck(
        {k: v * deg for k, v in mismatch.items()}, stated, fin_rms * deg, noise * deg, int(log.n)
    )


def law_flags(logs: list[FlightLog], ctl: Law) -> list[Flag]:
    """A flag for the first log whose fin does not follow the law: ``signal_sign`` (always
    untrustworthy) when it does with a signal's sign negated (:mod:`~.signcheck`),
    ``controller_delay`` when
    it follows it at another lag than the config states (0 to 27 samples tried; untrustworthy
    beyond what auvid models), ``controller_mismatch`` otherwise (untrustworthy when the law
    explains less than half of the fin's motion)."""
    for log in logs:
        c = law_check(log, ctl)
        if c is None:
            continue
        r0, lag = c.mismatch_deg[c.stated], c.best_lag
        name = f"{log.path}: " if len(logs) > 1 else ""
        command = ctl.closed_loop and ctl.command_units  # delta the command, not a fin

        if not c.holds:
            hint = sign_hint(log, ctl)
            if hint is not None:  # a sign the config got wrong explains it: say that first
                return [
                    Flag(
                        "signal_sign",
                        f"{name}{hint.line()}. The fit flies the law on the signals as "
                        "configured, so both models are wrong until the sign is fixed",
                        True,
                    )
                ]
        # white noise on the signals leaves the stated lag the best on a correct config: a
        # lag that does clearly better is the autopilot's, however small the mismatch looks
        if lag != c.stated and c.mismatch_deg[lag] <= LAG_GAIN * r0:
            ms = 1e3 * lag / log.rate_hz
            if lag > MAX_DELAY_SAMPLES:
                advice = (
                    f"that is more than the {MAX_DELAY_SAMPLES} samples auvid models: log the "
                    "fin command the autopilot computes, or log at a lower rate"
                )
            elif ctl.fin_limit_rad is not None:
                advice = (
                    f"a digital loop (sampled = true, delay_samples = {lag}) is not simulated "
                    "with a fin limit yet: fit a window in which the fin stays within its "
                    "limit, without fin_limit_deg"
                )
            else:
                advice = f"set [controller] sampled = true and delay_samples = {lag}"
            return [
                Flag(
                    "controller_delay",
                    f"{name}the logged fin follows [controller]'s law {lag} sample(s) "
                    f"({ms:.0f} ms) after its sample, the config says {c.stated}: RMS mismatch "
                    f"{_fin(r0, command)} as configured, "
                    f"{_fin(c.mismatch_deg[lag], command)} at {lag}, of "
                    f"{_fin(c.fin_rms_deg, command)} of fin motion. The fit flies the law as "
                    "configured, so both models carry the difference as dynamics and are "
                    f"biased; {advice}",
                    lag > MAX_DELAY_SAMPLES,
                )
            ]
        if c.holds:
            continue
        share = r0 / c.fin_rms_deg
        return [
            Flag(
                "controller_mismatch",
                f"{name}the logged fin does not follow [controller]'s law: RMS mismatch "
                f"{_fin(r0, command)} of {_fin(c.fin_rms_deg, command)} of fin motion "
                f"({100 * share:.0f} %). "
                f"The fit flies that law, so the models are biased: check {law_settings(ctl)}"
                ", their signs and units, fin_limit_deg, and that delta is the commanded fin "
                "(slow sensor noise on theta or q that the autopilot did not see also does "
                "this)",
                share > LAW_FAILS,
            )
        ]
    return []
