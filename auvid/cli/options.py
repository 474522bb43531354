"""The options and arguments commands share, one ``Annotated`` alias each (sqlite-utils'
shared options): a flag has one name, one meaning and one help text wherever it appears.

Names carry their unit: ``--rate-hz`` is the controller's loop rate and ``--log-rate-hz`` the
rate a log is written at; ``--fin-limit-deg``, ``--delay-s``, ``--f0-hz``. A command names
each parameter as the library names the setting it carries (``fin_limit_deg``,
``control_rate_hz``, ``robustness_samples``), so that a library error about a setting is
shown as the flag that set it (:func:`auvid.cli.exits.flags_of`).

An old spelling keeps working as a hidden alias (:data:`HIDDEN_ALIASES`: it is accepted, and
echoed in messages when typed, but --help shows only the new name). CHANGELOG.md lists them.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any

import typer

from auvid.cli.parse import flag_number

__all__ = [
    "HIDDEN_ALIASES",
    "hidden",
    "out_option",
    "LogArg",
    "VehicleArg",
    "ConfigOpt",
    "SalvageOpt",
    "JsonOpt",
    "QuietOpt",
    "ReportOutOpt",
    "PlotsOpt",
    "JobsOpt",
    "F0HzOpt",
    "DampingOpt",
    "SafetyOpt",
    "RateHzOpt",
    "DelaySOpt",
    "fin_limit_deg_option",
    "LogRateHzOpt",
    "min_phase_margin_deg_option",
    "force_option",
    "names",
    "DurationSOpt",
    "law_option",
]

# Old spelling -> the name --help shows. Each old spelling is declared on its option after
# the new one; the help shows only the new one.
HIDDEN_ALIASES = {
    "--f0": "--f0-hz",
    "--fin-limit": "--fin-limit-deg",
    "--rate": "--log-rate-hz",
    "--amplitude": "--amplitude-deg",
    "--period": "--period-s",
    "--duration": "--duration-s",
    "--trim": "--trim-deg",
    "--noise": "--noise-deg",
    "--min-phase-margin": "--min-phase-margin-deg",
    "--min-gain-margin": "--min-gain-margin-db",
    "--plots": "--no-plots",  # batch's; fit and design's --plots DIR is another option
}


def hidden(opts: Sequence[str], secondary_opts: Sequence[str] = ()) -> set[str]:
    """The old spellings among an option's names: those kept for the name it shows first."""
    return {o for o in (*opts, *secondary_opts) if opts and HIDDEN_ALIASES.get(o) == opts[0]}


def names(flag: str) -> tuple[str, ...]:
    """An option's declaration: its name, then its old spellings (hidden)."""
    return (flag, *(old for old, new in HIDDEN_ALIASES.items() if new == flag))


# Where a flag's meaning is one but its default depends on the command, a factory gives the
# definition and the command its "Default: ..." (the help up to it is the same everywhere).
def out_option(help: str, metavar: str = "FILE") -> Any:
    """``--out``: where a command writes what it makes. What that is (a report, a log, a
    folder) and its default differ by command, so each gives its own help."""
    return typer.Option("--out", metavar=metavar, help=help)


# --- what a command reads -------------------------------------------------------------------
LogArg = Annotated[
    Path,
    typer.Argument(
        metavar="LOG",
        help="Flight log: MCAP (ROS 2, JSON, protobuf), CSV, PX4 ULog, ArduPilot DataFlash, "
        "MAVLink telemetry, or a ROS 1 or ROS 2 bag.",
    ),
]
VehicleArg = Annotated[
    Path,
    typer.Argument(metavar="VEHICLE", help="Vehicle parameter file (TOML with a [vehicle] table)."),
]
ConfigOpt = Annotated[
    Path | None,
    typer.Option(
        "--config",
        metavar="FILE",
        help="Log config TOML; over an autopilot's log it may be partial (merged key by key). "
        "Default: the one the log gives (embedded in the MCAP, or an autopilot's own).",
    ),
]
SalvageOpt = Annotated[
    bool, typer.Option("--salvage", help="Use the intact part of a damaged log.")
]

# --- what it prints and writes --------------------------------------------------------------
JsonOpt = Annotated[bool, typer.Option("--json", help="Print only the JSON report.")]
QuietOpt = Annotated[
    bool, typer.Option("--quiet", "-q", help="No progress on stderr (shown only on a terminal).")
]
ReportOutOpt = Annotated[Path | None, out_option("Write the JSON report here.")]
PlotsOpt = Annotated[
    Path | None, typer.Option("--plots", metavar="DIR", help="Write PNG figures here.")
]
JobsOpt = Annotated[
    int | None,
    typer.Option("--jobs", metavar="N", help="Configurations run at once. Default: the cores."),
]

# --- the design -----------------------------------------------------------------------------
F0HzOpt = Annotated[
    str | None,
    typer.Option(
        *names("--f0-hz"),
        metavar="HZ|auto",
        help='Closed-loop natural frequency f0, Hz, or "auto" (the fastest that passes every '
        "check). Default 0.5.",
    ),
]
DampingOpt = Annotated[
    float | None,
    typer.Option(
        "--damping",
        metavar="D",
        parser=flag_number,
        help="Closed-loop damping ratio. Default 1/sqrt(2) = 0.70711.",
    ),
]
SafetyOpt = Annotated[
    float | None,
    typer.Option(
        "--safety",
        metavar="X",
        parser=flag_number,
        help="Factor >= 1 on gamma_p, gamma_d of (23). Default 1.",
    ),
]

# --- the loop as it runs: rates, delay, fin ---------------------------------------------------
RateHzOpt = Annotated[
    float | None,
    typer.Option(
        "--rate-hz",
        metavar="HZ",
        parser=flag_number,
        help="The controller's loop rate, Hz. Default: the loop rate of the fit's law (an "
        "autopilot's own), else the rate of the fit's log.",
    ),
]
DelaySOpt = Annotated[
    float | None,
    typer.Option(
        "--delay-s",
        metavar="S",
        parser=flag_number,
        help="Delay from the sample to the fin command, s. Default: the fit's digital law's "
        "own (its delay_samples), else one period of --rate-hz.",
    ),
]


def fin_limit_deg_option(default: str) -> Any:
    """``--fin-limit-deg``: the fin limit, deg. Its meaning is one; where a command takes its
    default from differs (design: the log's [controller]; simulate: none), so each says."""
    return typer.Option(
        *names("--fin-limit-deg"),
        metavar="DEG",
        parser=flag_number,
        help=f"Fin limit, deg. Default: {default}.",
    )


LogRateHzOpt = Annotated[
    float,
    typer.Option(
        *names("--log-rate-hz"),
        metavar="HZ",
        parser=flag_number,
        help="The rate the log is written at, Hz.",
    ),
]


# --- what the gains must reach ----------------------------------------------------------------
def min_phase_margin_deg_option(help: str) -> Any:
    """``--min-phase-margin-deg``: the least sampled phase margin on G3, deg. design's
    threshold for recommending a set and batch's gate on the set flown: one setting that
    each command applies in its own way, so each gives its own help."""
    return typer.Option(
        *names("--min-phase-margin-deg"), metavar="DEG", parser=flag_number, help=help
    )


def force_option(help: str) -> Any:
    """``--force``: go on past a refusal that a flag can stand for instead. What it goes
    past differs by command (design: a fit flagged untrustworthy; fit: flying time without
    pitch excitation), so each gives its own help."""
    return typer.Option("--force", help=help)


# --- flights: simulated, planned ----------------------------------------------------------
DurationSOpt = Annotated[
    float,
    typer.Option(*names("--duration-s"), metavar="S", parser=flag_number, help="Log length, s."),
]


def law_option(instead: str, fit_report: bool = False) -> Any:
    """``--law CONFIG``: the law to fly; without it, the command flies ``instead``."""
    also = " CONFIG may also be a fit report (the law its fit flew)." if fit_report else ""
    return typer.Option(
        "--law",
        metavar="CONFIG",
        help="Fly the law of this config's [controller] (any type: pid, statespace, a preset "
        f"with its params file), at its own loop rate. Default: {instead}.{also}",
    )
