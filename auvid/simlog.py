"""``auvid simulate`` as one call: a model in, a flight log file out::

    s = auvid.simulate_log("sample_logs/vt475-nominal.model.json", "sim.mcap", seed=1)
    s.path, s.log.rate_hz, s.controller

Settings are in the units a user gives them (degrees, seconds, Hz, as the command line's
flags); :func:`auvid.synth.synthesize` flies the loop in radians. Every setting is checked
here, before any work, and a bad one is refused naming its keyword (``log_rate_hz = 0``);
the command line names its flag instead (``--log-rate-hz 0``). A rule that weighs two
settings names both: a loop that the command would never move (``kp = ki = 0``), a log too
short or too long for its rate (``duration_s = 3, log_rate_hz = 1``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from auvid.bounds import BOUNDS, check, within
from auvid.control import PID, Law
from auvid.errors import AuvidError, checked_init, checked_keywords
from auvid.logs.flightlog import FlightLog
from auvid.logs.writers import check_log_target, write_log
from auvid.modelfile import load_model_file
from auvid.models import ModelPair, SecondOrderModel, ThirdOrderModel
from auvid.numeric import plain
from auvid.synth import PROFILES, check_samples, no_response, synthesize

__all__ = ["SimulatedLog", "simulate_log", "check_simulation", "read_theta_r"]

ORDERS = (2, 3)


@checked_init
@dataclass(frozen=True)
class SimulatedLog:
    """A simulated log as written: its ``path``, the flight (``log``, rad and rad/s on the
    log's grid) and the ``[controller]`` table its config records (fin limit in degrees)."""

    path: Path
    log: FlightLog
    controller: dict[str, Any]


def check_simulation(
    *,
    order: int,
    kp: float,
    kd: float,
    ki: float,
    fin_limit_deg: float | None,
    delay_samples: int | None,
    profile: str,
    amplitude_deg: float,
    period_s: float,
    duration_s: float,
    log_rate_hz: float,
    noise_deg: tuple[float, float, float],
    trim_deg: float,
    seed: int,
) -> None:
    """Refuse, before any work, a simulation :func:`simulate_log` could not or should not
    run: each setting against :mod:`auvid.bounds`, then the rules between them."""
    if order not in ORDERS:
        raise AuvidError.bad_value("order", order, "fly the second- or third-order model: 2 or 3")
    if profile not in PROFILES:
        raise AuvidError.bad_value("profile", profile, f"use one of {', '.join(PROFILES)}")
    for key, bound, value in (
        ("log_rate_hz", "rate_hz", log_rate_hz),
        ("duration_s", "duration_s", duration_s),
        ("period_s", "period_s", period_s),
        ("amplitude_deg", "amplitude_deg", amplitude_deg),
        ("trim_deg", "trim_deg", trim_deg),
        ("kp", "kp", kp),
        ("kd", "kd", kd),
        ("ki", "ki", ki),
        ("seed", "seed", seed),
    ):
        check(bound, value, param=key, error=AuvidError)
    if fin_limit_deg is not None:
        check("fin_limit_deg", fin_limit_deg, error=AuvidError)
    if kp == 0 and ki == 0:
        raise no_response(kp, ki)
    if len(noise_deg) != 3:
        raise AuvidError.bad_value("noise_deg", noise_deg, "give three SDs: theta, q, delta")
    for sd in noise_deg:
        check("noise_sd", sd, param="noise_deg", error=AuvidError)
    check_samples(duration_s, log_rate_hz, period_s, rate_key="log_rate_hz")


MAX_THETA_R_BYTES = 200_000_000  # a day of theta_r at 100 Hz is 150 MB of CSV


def read_theta_r(path: str | Path, log_rate_hz: float) -> np.ndarray:
    """A theta_r sequence to fly (rad, one value a sample at ``log_rate_hz``): a CSV of
    ``t`` (s) and ``theta_r`` (deg), as ``auvid plan`` writes it, sampled uniformly at that
    rate or a whole multiple of it (a plan for a law faster than its log, taken at the
    log's samples). Anything else is refused naming the file and what to change."""
    import pandas as pd

    from auvid.output import add_input

    p = Path(path)
    where = f"--theta-r {p}"  # the file is the flag's value: the messages name both
    if p.suffix.lower() != ".csv":
        raise AuvidError(
            f"{where}: give theta_r as a CSV of t (s) and theta_r (deg), as auvid plan writes "
            "it (auvid plan --format csv)"
        )
    if not p.is_file():
        raise AuvidError(f"{where}: no such file")
    if p.stat().st_size > MAX_THETA_R_BYTES:
        raise AuvidError(f"{where}: {p.stat().st_size:,} bytes, more than a plan can hold")
    add_input(p)
    try:
        table = pd.read_csv(p, skipinitialspace=True)
    except (ValueError, OSError, UnicodeDecodeError) as e:
        raise AuvidError(f"{where}: not a readable CSV ({type(e).__name__}: {e})"[:300]) from None
    missing = [c for c in ("t", "theta_r") if c not in table.columns]
    if missing:
        have = ", ".join(map(str, table.columns[:8]))
        raise AuvidError(f"{where}: no column {missing[0]!r} (it has {have}); give t and theta_r")
    cols = {}
    for c in ("t", "theta_r"):
        v = pd.to_numeric(table[c], errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise AuvidError(f"{where}: {c} in row {bad[0] + 2} is not a finite number")
        cols[c] = v
    t, r = cols["t"], cols["theta_r"]
    if t.size < 2:
        raise AuvidError(f"{where}: {t.size} row(s); a flight needs theta_r over time")
    dt = np.diff(t)
    step = float(np.median(dt))
    if step <= 0 or np.max(np.abs(dt - step)) > 1e-6 + 1e-4 * step:
        k = int(np.argmax(np.abs(dt - step)))
        raise AuvidError(
            f"{where}: t is not sampled uniformly (row {k + 3} follows the one before by "
            f"{dt[k]:.6g} s where most rows step by {step:.6g} s); give theta_r at one rate"
        )
    rate = 1.0 / step
    if rate < 1.0 and 1.0 <= 1000 * rate:  # 50 "Hz" of milliseconds reads as 0.05 Hz
        raise AuvidError(
            f"{where}: t steps by {step:.6g}, {rate:.6g} Hz if it is in seconds: is t in "
            f"milliseconds? give t in seconds (divide it by 1000: {1000 * rate:.6g} Hz)"
        )
    every = round(rate / log_rate_hz)  # a plan for a law faster than its log: its log's rate
    if every < 1 or abs(rate - every * log_rate_hz) > 1e-4 * rate:
        raise AuvidError.bad_value(
            "log_rate_hz",
            log_rate_hz,
            f"{p} holds theta_r at {rate:.6g} Hz; write the log at that rate or a whole "
            f"fraction of it (--log-rate-hz {rate:.6g}, or the plan's log_rate_hz)",
        )
    t, r = t[::every], r[::every]
    peak = float(np.max(np.abs(r)))
    if peak == 0:
        raise AuvidError(f"{where}: theta_r is 0 throughout; give a sequence that moves")
    for key, value, what in (
        ("duration_s", float(t[-1] - t[0]), "lasts"),
        ("pitch_limit_deg", peak, "reaches"),  # a command beyond 90 deg is not a pitch
    ):
        if not within(key, value):
            b = BOUNDS[key]
            raise AuvidError(
                f"{where}: theta_r {what} {value:.6g} {b.unit}, beyond {b.what} ({b.lo:g} to "
                f"{b.hi:g} {b.unit}); check the file's units (theta_r in deg, t in s)"
            )
    return np.radians(r)


def _config(path: Path) -> Any:
    """The config of ``path``: a config file, or the config a fit report records (the law
    the fit flew)."""
    from auvid.config.logconfig import ConfigTable, load_log_config
    from auvid.schemas import load_report, report_kind

    if path.suffix.lower() != ".json":
        return load_log_config(path)
    doc = load_report(path)  # checked against its schema, as every report read back
    if report_kind(doc) != "fit":
        raise AuvidError.bad_value(
            "law",
            str(path),
            f"a JSON law is a fit report's config; this is a {report_kind(doc)} report",
        )
    return ConfigTable(doc["config"], f"{path} (its config)", path.parent).parse()


def _law(law: Law | str | Path, fin_limit_rad: float | None, log_rate_hz: float) -> Law:
    """The law to fly: given, or the ``[controller]`` of a config file; with the fin limit
    given, and a loop rate the log's rate divides."""
    from auvid.sampling import rate_problem

    if not isinstance(law, Law):
        law = _config(Path(law)).controller
    if not law.closed_loop:
        raise AuvidError.bad_value(
            "law", law.type, 'a simulated flight needs a law that closes the loop, not "none"'
        )
    if fin_limit_rad is not None:
        law = law.timed(law.rate_hz, law.delay_samples, fin_limit_rad)
    problem = rate_problem(law, 1.0 / log_rate_hz)
    if problem is not None:
        raise AuvidError.bad_value("log_rate_hz", log_rate_hz, problem)
    return law


@checked_keywords
def simulate_log(
    model: str | Path | ModelPair,
    out: str | Path,
    *,
    order: int = 3,
    kp: float = -2.0,
    kd: float = -1.0,
    ki: float = 0.0,
    fin_limit_deg: float | None = None,
    delay_samples: int | None = None,
    profile: str = "steps",
    amplitude_deg: float = 10.0,
    period_s: float = 15.0,
    duration_s: float = 180.0,
    log_rate_hz: float = 50.0,
    noise_deg: tuple[float, float, float] = (0.2, 0.5, 0.3),
    trim_deg: float = 0.0,
    encoding: str = "ros2",
    seed: int = 0,
    law: Law | str | Path | None = None,
    theta_r: str | Path | None = None,
) -> SimulatedLog:
    """Fly ``model`` (a model file, a fit report or a :class:`ModelPair`; its ``order`` 2 or
    3 model) under a PID controller through a commanded-pitch ``profile`` and write the log
    to ``out`` (.mcap with ``encoding`` "ros2" or "json" messages, or .csv).

    Gains ``kp`` (rad/rad), ``kd`` (s), ``ki`` (1/s); ``fin_limit_deg``: fin saturation
    (None: none); ``delay_samples``: a digital autopilot at the log's rate, its command
    reaching the fin that many samples later (None: the continuous law). The profile
    (:func:`auvid.synth.profile`) of ``amplitude_deg`` and ``period_s``; a log of
    ``duration_s`` at ``log_rate_hz``; white noise of standard deviations ``noise_deg``
    (theta deg, q deg/s, delta deg); a constant fin offset ``trim_deg`` the plant sees;
    everything random drawn from ``seed``. ``law``: any law to fly instead of the PID
    (:mod:`auvid.control`), or a config file whose ``[controller]`` names it (a digital law
    runs at its own loop rate, a whole multiple of ``log_rate_hz``, the log written at
    ``log_rate_hz``); ``fin_limit_deg``, when given, is then its fin limit. ``theta_r``: a
    plan's CSV to fly from rest instead of the profile (:func:`read_theta_r`)."""
    # numpy's numbers as Python's, so that the log's config and its JSON hold Python's
    order, kp, kd, ki, fin_limit_deg, delay_samples, seed, amplitude_deg, period_s = map(
        plain, (order, kp, kd, ki, fin_limit_deg, delay_samples, seed, amplitude_deg, period_s)
    )
    duration_s, log_rate_hz, trim_deg = map(plain, (duration_s, log_rate_hz, trim_deg))
    if isinstance(noise_deg, list | tuple | np.ndarray):
        noise_deg = tuple(plain(v) for v in noise_deg)
    check_simulation(
        order=order,
        kp=kp,
        kd=kd,
        ki=ki,
        fin_limit_deg=fin_limit_deg,
        delay_samples=delay_samples,
        profile=profile,
        amplitude_deg=amplitude_deg,
        period_s=period_s,
        duration_s=duration_s,
        log_rate_hz=log_rate_hz,
        noise_deg=noise_deg,
        trim_deg=trim_deg,
        seed=seed,
    )
    reference = None if theta_r is None else read_theta_r(theta_r, log_rate_hz)
    out = Path(out)
    check_log_target(out, encoding)
    pair = model if isinstance(model, ModelPair) else load_model_file(model)
    plant = _plant(pair, order)
    digital: dict[str, Any] = (
        {} if delay_samples is None else {"sampled": True, "delay_samples": delay_samples}
    )
    fin_limit_rad = None if fin_limit_deg is None else math.radians(fin_limit_deg)
    ctl = (
        PID(kp=kp, kd=kd, ki=ki, fin_limit_rad=fin_limit_rad, **digital)
        if law is None
        else _law(law, fin_limit_rad, log_rate_hz)
    )
    sd_theta, sd_q, sd_delta = (math.radians(sd) for sd in noise_deg)
    # a plan starts from rest at trim, as it was planned
    planned: dict[str, Any] = {} if reference is None else {"theta_r": reference, "theta0_rad": 0.0}
    log = synthesize(
        plant,
        ctl,
        kind=profile,
        amplitude_rad=math.radians(amplitude_deg),
        period_s=period_s,
        duration_s=duration_s,
        rate_hz=log_rate_hz,
        noise_rad=(sd_theta, sd_q, sd_delta),
        trim_rad=math.radians(trim_deg),
        seed=seed,
        **planned,
    )
    # the table as given (25 deg stays 25, not 25.000000000000004); a law as a config has it
    controller: dict[str, Any] = (
        {"kp": kp, "kd": kd, "ki": ki, **digital}
        if law is None
        else {k: v for k, v in ctl.to_dict().items() if v is not None}
    ) | ({} if fin_limit_deg is None else {"fin_limit_deg": fin_limit_deg})
    path = write_log(out, log, out.stem, controller, encoding, seed)
    return SimulatedLog(path=path, log=log, controller=controller)


def _plant(pair: ModelPair, order: int) -> SecondOrderModel | ThirdOrderModel:
    if order == 2:
        return pair.second_order
    if pair.third_order is None:
        raise AuvidError.bad_value(
            "order", order, f"{pair.source} has no third-order model; fly order 2"
        )
    return pair.third_order
