"""``auvid simulate MODEL --out LOG``: a flight log flown by a model under a controller
(:func:`auvid.simulate_log`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from auvid.cli.app import command
from auvid.cli.options import (
    DurationSOpt,
    LogRateHzOpt,
    fin_limit_deg_option,
    law_option,
    names,
    out_option,
)
from auvid.cli.parse import flag_number
from auvid.errors import AuvidError

__all__ = ["simulate"]

LawOpt = Annotated[Path | None, law_option("the PID of --kp/--kd/--ki/--digital", fit_report=True)]
FinLimitDegOpt = Annotated[float | None, fin_limit_deg_option("none")]
ModelArg = Annotated[Path, typer.Argument(metavar="MODEL", help="Model JSON or fit report to fly.")]
OutOpt = Annotated[Path, out_option("Log to write: .mcap or .csv.")]
OrderOpt = Annotated[
    int, typer.Option("--order", metavar="2|3", help="Fly the second- or third-order model.")
]
KpOpt = Annotated[
    float, typer.Option("--kp", metavar="KP", parser=flag_number, help="Controller kp, rad/rad.")
]
KdOpt = Annotated[
    float, typer.Option("--kd", metavar="KD", parser=flag_number, help="Controller kd, s.")
]
KiOpt = Annotated[
    float, typer.Option("--ki", metavar="KI", parser=flag_number, help="Controller ki, 1/s.")
]
ProfileOpt = Annotated[
    str,
    typer.Option("--profile", metavar="NAME", help="steps, doublet, 3211, chirp or multisine."),
]
AmplitudeDegOpt = Annotated[
    float,
    typer.Option(
        *names("--amplitude-deg"), metavar="DEG", parser=flag_number, help="theta_r amplitude, deg."
    ),
]
PeriodSOpt = Annotated[
    float,
    typer.Option(*names("--period-s"), metavar="S", parser=flag_number, help="Profile period, s."),
]
NoiseDegOpt = Annotated[
    str,
    typer.Option(
        *names("--noise-deg"),
        metavar="TH,Q,DE",
        help="Noise SD of theta (deg), q (deg/s), delta (deg).",
    ),
]
EncodingOpt = Annotated[
    str,
    typer.Option(
        "--encoding",
        metavar="ros2|json",
        help="MCAP messages: ros2 (sensor_msgs/Imu, std_msgs/Float64) or json.",
    ),
]
TrimDegOpt = Annotated[
    float,
    typer.Option(
        *names("--trim-deg"),
        metavar="DEG",
        parser=flag_number,
        help="Constant fin offset the plant sees, deg.",
    ),
]
DigitalOpt = Annotated[
    int | None,
    typer.Option(
        "--digital",
        metavar="N",
        help="Fly a digital autopilot at the log's rate, N samples from command to fin "
        "(as [controller] sampled = true, delay_samples = N). Default: the continuous law.",
    ),
]
SeedOpt = Annotated[int, typer.Option("--seed", metavar="N", help="Random seed (deterministic).")]
ThetaROpt = Annotated[
    Path | None,
    typer.Option(
        "--theta-r",
        metavar="CSV",
        help="Fly this theta_r (t s, theta_r deg; auvid plan's CSV) from rest instead of "
        "--profile; --log-rate-hz is its rate or a whole fraction of it (a plan's "
        "log_rate_hz).",
    ),
]


@command(short_help="Make a flight log from a model and a controller.")
def simulate(
    model: ModelArg,
    out: OutOpt,
    order: OrderOpt = 3,
    kp: KpOpt = -2.0,
    kd: KdOpt = -1.0,
    ki: KiOpt = 0.0,
    fin_limit_deg: FinLimitDegOpt = None,
    profile: ProfileOpt = "steps",
    amplitude_deg: AmplitudeDegOpt = 10.0,
    period_s: PeriodSOpt = 15.0,
    duration_s: DurationSOpt = 180.0,
    log_rate_hz: LogRateHzOpt = 50.0,
    noise_deg: NoiseDegOpt = "0.2,0.5,0.3",
    encoding: EncodingOpt = "ros2",
    trim_deg: TrimDegOpt = 0.0,
    delay_samples: DigitalOpt = None,
    seed: SeedOpt = 0,
    law: LawOpt = None,
    theta_r: ThetaROpt = None,
) -> None:
    """Make a flight log from a model, a PD/PID controller and a commanded-pitch profile.

    \b
    Example: auvid simulate sample_logs/vt475-nominal.model.json --out /tmp/sim.mcap --seed 1

    \b
    Any law: --law vehicle.toml flies its [controller] (e.g. preset = "ardupilot").
    A plan: --theta-r plan.csv flies the theta_r auvid plan wrote, from rest.
    """
    from auvid.output import commit
    from auvid.simlog import simulate_log

    s = simulate_log(
        model,
        out,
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
        noise_deg=_noise(noise_deg),
        trim_deg=trim_deg,
        encoding=encoding,
        seed=seed,
        law=law,
        theta_r=theta_r,
    )
    commit()
    _wrote(s, f"profile {profile}" if theta_r is None else f"theta_r from {theta_r}")


def _wrote(s: Any, what: str) -> None:
    """What was written, and for a CSV the config that fits it."""
    typer.echo(f"wrote {s.path} ({s.log.t.size} samples at {s.log.rate_hz:g} Hz, {what})")
    if s.path.suffix.lower() == ".csv":  # an MCAP carries its config; a CSV does not
        typer.echo(
            f'to fit it, give a config (unit = "deg") whose [controller] has '
            f"{_table(s.controller)}",
            err=True,
        )


def _noise(text: str) -> tuple[float, float, float]:
    """``--noise-deg theta,q,delta``: three standard deviations (deg, deg/s, deg)."""
    try:
        sd = [float(x) for x in text.split(",")]
    except ValueError:
        sd = []
    if len(sd) != 3:
        raise AuvidError.bad_value(
            "noise_deg", text, "give three SDs theta,q,delta, e.g. 0.2,0.5,0.3"
        )
    return (sd[0], sd[1], sd[2])


def _table(controller: dict[str, Any]) -> str:
    """A ``[controller]`` table on one line, as a config writes it."""

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return str(v).lower()
        if isinstance(v, int | float):
            return f"{v:g}"
        return f'"{v}"' if isinstance(v, str) else str(v)

    if "parameters" in controller:  # a preset: its name and parameter file, as a config has
        c = controller
        keys = {"preset": c["type"], "params": c.get("params_file") or "<the parameter file>"}
        for k in ("fin_per_command_deg", "delay_samples", "rate_hz"):
            if c.get(k) is not None:
                keys[k] = c[k]
        controller = keys
    return ", ".join(f"{k} = {value(v)}" for k, v in controller.items() if v is not None)
