"""The ``auvid`` command line: parse, call one library function, print.

Errors a user can cause are :class:`auvid.errors.AuvidError`; they are caught once here
(:func:`_friendly`) and become a one-line message on stderr with exit code 2.
"""

from __future__ import annotations

import errno
import functools
import math
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
from typer.core import TyperGroup
from typer.exceptions import TyperException

from auvid.errors import AuvidError

__all__ = ["app", "main"]


class _Group(TyperGroup):
    """The root command: every failure a user can cause, including a mistyped flag, is one
    line on stderr (``auvid: error: ...``) and exit code 2, never a box or a traceback."""

    def main(  # type: ignore[override]
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        **extra: Any,
    ) -> Any:
        code = _run(self, args, prog_name, complete_var, extra)
        if standalone_mode:
            sys.exit(code)
        return code


def _one_line(text: str) -> str:
    """A message on one printable line, not longer than a screenful."""
    flat = " ".join(str(text).split())
    flat = "".join(c if c.isprintable() else repr(c)[1:-1] for c in flat)
    return flat if len(flat) <= 1000 else flat[:997] + "..."


def _fail(message: str) -> int:
    """Print the one-line error (if stderr can take it); the exit code is 2 either way."""
    try:
        typer.echo(f"auvid: error: {_one_line(message)}", err=True)
    except OSError:
        pass
    return 2


def _run(
    group: TyperGroup,
    args: Sequence[str] | None,
    prog_name: str | None,
    complete_var: str | None,
    extra: dict[str, Any],
) -> int:
    with warnings.catch_warnings():
        # numpy's overflow warnings on hostile numbers: the refusal or the report says it
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            rv = TyperGroup.main(
                group,
                args=args,
                prog_name=prog_name or "auvid",
                complete_var=complete_var,
                standalone_mode=False,
                **extra,
            )
            code = rv if isinstance(rv, int) else 0
            if code == 130:  # typer's answer to KeyboardInterrupt
                typer.echo("auvid: interrupted", err=True)
            sys.stdout.flush()
            return code
        except TyperException as e:  # click's usage errors, as typer carries them
            if type(e).__name__ == "NoArgsIsHelpError":
                return 2  # the help was shown
            ctx = getattr(e, "ctx", None)
            hint = f" (see {ctx.command_path} --help)" if ctx is not None else ""
            return _fail(f"{e.format_message()}{hint}")
        except typer.Abort:
            typer.echo("auvid: interrupted", err=True)
            return 130
        except OSError as e:
            # stdout on a full device or a closed pipe: the files were written already
            _silence_stdout()
            reason = e.strerror or type(e).__name__
            if e.errno == errno.EPIPE:
                return 1
            return _fail(f"cannot write the output ({reason})")
        except Exception as e:  # a bug: still one line, and the way to see more
            if os.environ.get("AUVID_DEBUG"):
                raise
            return _fail(
                f"internal error ({type(e).__name__}: {e}); please report it with the command "
                "(AUVID_DEBUG=1 shows the traceback)"
            )


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that the exit's flush of what is left cannot fail."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        return  # not a real file (a test runner's buffer)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


app = typer.Typer(
    name="auvid",
    cls=_Group,
    help="Identify AUV pitch-axis models from flight logs and design PD pitch controllers."
    "\n\n\b\nExample: auvid fit sample_logs/vt475-nominal.mcap && auvid design --f0 0.5",
    no_args_is_help=True,
    # Help is printed as written: rich markup would swallow "[vehicle]" and "[[configuration]]"
    # and show every flag with a value placeholder.
    rich_markup_mode=None,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)
analyze_app = typer.Typer(
    help="Analyses of a physical parameter set: identifiability (15) and stability (17)."
    "\n\n\b\nExample: auvid analyze stability configs/vt475-vehicle.toml"
    "\nExample: auvid analyze identifiability configs/vt475-vehicle.toml",
    no_args_is_help=True,
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.add_typer(
    analyze_app, name="analyze", short_help="Identifiability and stability of a vehicle file."
)

F = TypeVar("F", bound=Callable[..., Any])

# Options several commands share.
LogArg = Annotated[
    Path,
    typer.Argument(metavar="LOG", help="Flight log: MCAP (ROS 2, JSON, protobuf) or CSV."),
]
ConfigOpt = Annotated[
    Path | None,
    typer.Option(
        "--config", metavar="FILE", help="Log config TOML. Default: the one embedded in the MCAP."
    ),
]
SalvageOpt = Annotated[
    bool, typer.Option("--salvage", help="Use the intact part of a damaged MCAP.")
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print only the JSON report.")]
QuietOpt = Annotated[
    bool, typer.Option("--quiet", "-q", help="No progress on stderr (shown only on a terminal).")
]
OutOpt = Annotated[
    Path | None, typer.Option("--out", metavar="FILE", help="Write the JSON report here.")
]
VehicleArg = Annotated[
    Path,
    typer.Argument(metavar="VEHICLE", help="Vehicle parameter file (TOML with a [vehicle] table)."),
]


# The library names a bad setting as the Python API and the config files spell it; these are
# the flags that set them here.
FLAGS = {
    "f0_hz": "--f0",
    "damping": "--damping",
    "safety": "--safety",
    "validate": "--validate",
    "control_rate_hz": "--rate-hz",
    "delay_s": "--delay-s",
    "actuator_bandwidth_hz": "--actuator-bandwidth-hz",
    "actuator_rate_limit_deg_s": "--actuator-rate-limit-deg-s",
    "fin_limit_deg": "--fin-limit-deg",
    "step_deg": "--step-deg",
    "min_phase_margin_deg": "--min-phase-margin",
    "min_gain_margin_db": "--min-gain-margin",
    "max_delta": "--max-delta",
    "prefer": "--prefer",
    "robustness_samples": "--samples",
    "seed": "--seed",
    "export": "--export",
    "export_gains": "--export-gains",
    "fin_per_command_deg": "--fin-per-command-deg",
    "ros2_node": "--ros2-node",
    "ros2_names": "--ros2-names",
}
# The arguments that name files a command reads: no output of the command may replace them.
INPUT_ARGS = ("log", "config", "model", "report_file", "inputs", "vehicle")


def _friendly(fn: F) -> F:
    """Run a command in its own output scope (inputs guarded, outputs staged until they are
    all written) and turn an AuvidError into ``auvid: error: ...`` and exit code 2."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from auvid.output import add_input, command

        with command():
            for name in INPUT_ARGS:
                value = kwargs.get(name)
                for p in value if isinstance(value, list) else [value]:
                    if isinstance(p, Path):
                        add_input(p)
            try:
                return fn(*args, **kwargs)
            except AuvidError as e:
                text = e.with_flag(FLAGS[e.param]) if e.param in FLAGS else str(e)
                raise typer.Exit(code=_fail(text)) from None

    return wrapper  # type: ignore[return-value]


def _emit(
    report: dict[str, Any],
    out: Path | None,
    as_json: bool,
    summary: Any,
    figures: list[Path] | None = None,
) -> None:
    """Write ``report`` to ``out`` with every file the command staged before it (all or
    none), then print JSON alone or the human summary, and what was written (the report,
    the ``figures``)."""
    from auvid.output import commit, to_json, write_json
    from auvid.report.text import print_renderable

    if out is not None:
        write_json(out, report, "--out")
    commit()
    if as_json:
        sys.stdout.write(to_json(report))
    else:
        print_renderable(summary)
        if out is not None:
            typer.echo(f"wrote {out}")
        if figures:
            typer.echo(f"wrote {', '.join(map(str, figures))}")


def _parse_gains(text: str) -> Any:
    from auvid.errors import DesignError
    from auvid.gains import Gains

    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) not in (2, 3):
        raise DesignError(
            f"--gains {text!r}: give Kp,Kd or Kp,Kd,Ki as numbers, e.g. --gains=-5.22,-1.91"
        )
    if not all(math.isfinite(v) for v in values):
        raise DesignError(f"--gains {text!r}: gains must be finite")
    for k in values:
        _bounded("gain", k, "--gains")
    return Gains(*values)


def _parse_f0(text: str | None) -> float | str | None:
    from auvid.errors import DesignError

    if text is None or text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise DesignError.bad_value("f0_hz", text, 'give the frequency in Hz, or "auto"') from None


EXPORT_SUFFIXES = {
    ".yaml": "ros2",
    ".yml": "ros2",
    ".params": "px4",
    ".toml": "toml",
    ".json": "json",
}


def _bounded(key: str, value: Any, flag: str) -> Any:
    """``value`` when inside the bound ``key`` of :mod:`auvid.bounds`, else the
    one-line error that names the flag, the value and the range."""
    from auvid.bounds import check

    return check(key, value, flag=flag, error=AuvidError)


def _config_arg(config: Path | None) -> Any:
    from auvid.config import load_log_config

    return load_log_config(config) if config is not None else None


@app.command(short_help="What is in a log, and whether it is ready to fit.")
@_friendly
def inspect(
    log: LogArg,
    config: ConfigOpt = None,
    salvage: SalvageOpt = False,
    as_json: JsonOpt = False,
) -> None:
    """What is in a log and whether it is ready to fit: topics or columns and every numeric
    field in them (to write a config from), rates, ranges with units, gaps bridged, fin
    saturation, the excitation.

    Exit codes: 0 ready to fit; 1 not ready to fit (the reasons are printed); 2 the log or
    config cannot be read (one line).

    \b
    Example: auvid inspect sample_logs/vt475-nominal.mcap
    Example: auvid inspect flight.mcap --json > flight.inspect.json
    """
    from auvid.errors import LogError
    from auvid.logs import read_raw
    from auvid.logs.condition import condition
    from auvid.report.inspectreport import inspect_report, partial_inspect_report
    from auvid.report.text import inspect_summary

    raw, cfg, used = read_raw(log, _config_arg(config), salvage, partial=True)
    report = None
    if cfg is not None and not raw.missing:
        try:
            report = inspect_report(condition(raw, cfg, used), cfg)
        except LogError as e:  # the signals are there but unusable: say so, with the rest
            report = partial_inspect_report(raw, cfg, used, problem=str(e))
    if report is None:
        report = partial_inspect_report(raw, cfg, used)
    _emit(report, None, as_json, inspect_summary(report))
    if not report["ready_to_fit"]:
        raise typer.Exit(code=1)  # scripts can tell: 0 ready, 1 not ready, 2 unreadable


@app.command(short_help="Identify second- and third-order pitch models from a log.")
@_friendly
def fit(
    log: LogArg,
    config: ConfigOpt = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", metavar="FILE", help="JSON report. Default: reports/<log stem>.fit.json."
        ),
    ] = None,
    plots: Annotated[
        Path | None, typer.Option("--plots", metavar="DIR", help="Write PNG figures here.")
    ] = None,
    validate: Annotated[
        float | None,
        typer.Option(
            "--validate", metavar="FRACTION", help="Hold out this final fraction, e.g. 0.3."
        ),
    ] = None,
    salvage: SalvageOpt = False,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Identify second- and third-order pitch models by closed-loop simulation (J of (32)):
    Table 1 in the terminal, the JSON report to --out. A fit that takes more than a second
    shows its progress on stderr when that is a terminal.

    \b
    Example: auvid fit sample_logs/vt475-nominal.mcap --plots reports/plots
    Example: auvid fit flight.csv --config configs/vt475-nominal.toml --validate 0.3
    """
    from auvid.output import check_target
    from auvid.pipeline import fit as run_fit
    from auvid.report.progressline import ProgressLine
    from auvid.report.text import fit_summary

    out = out if out is not None else Path("reports") / f"{log.stem}.fit.json"
    check_target(out, "--out")
    if plots is not None:
        check_target(plots / f"{log.stem}.fit.png", "--plots")
    with ProgressLine(quiet) as progress:
        run = run_fit(
            log, _config_arg(config), salvage=salvage, validate=validate, progress=progress
        )
    report = run.to_dict()
    files: list[Path] = []
    if plots is not None:
        from auvid.output import write_bytes
        from auvid.pipeline.fitrun import run_fit_figures
        from auvid.report.figureset import list_plots, plot_paths

        figs = run_fit_figures(run)
        files = [
            write_bytes(plots / f"{log.stem}.{name}", png, "--plots") for name, png in figs.items()
        ]
        list_plots(report, plot_paths(files, out), list(figs.values()))
    _emit(report, out, as_json, fit_summary(report), files)


@app.command(short_help="Design PD pitch gains, check them, and say which to fly.")
@_friendly
def design(
    model: Annotated[
        Path | None,
        typer.Argument(
            metavar="MODEL",
            help="Model JSON or fit report. Default: the newest reports/*.fit.json.",
        ),
    ] = None,
    f0: Annotated[
        str | None,
        typer.Option(
            "--f0",
            metavar="HZ|auto",
            help='Closed-loop natural frequency f0, Hz, or "auto" (the fastest that passes '
            "every check). Default 0.5.",
        ),
    ] = None,
    damping: Annotated[
        float | None,
        typer.Option(
            "--damping", metavar="D", help="Closed-loop damping ratio. Default 1/sqrt(2) = 0.70711."
        ),
    ] = None,
    gains: Annotated[
        str | None,
        typer.Option(
            "--gains",
            metavar="KP,KD[,KI]",
            help="Also assess these gains (rad/rad, s, 1/s); write negative ones as "
            "--gains=-5.22,-1.91. Default: the controller that flew the log.",
        ),
    ] = None,
    safety: Annotated[
        float | None,
        typer.Option(
            "--safety", metavar="X", help="Factor >= 1 on gamma_p, gamma_d of (23). Default 1."
        ),
    ] = None,
    rate_hz: Annotated[
        float | None,
        typer.Option(
            "--rate-hz", metavar="HZ", help="Controller sample rate. Default: the fit log's rate."
        ),
    ] = None,
    delay_s: Annotated[
        float | None,
        typer.Option(
            "--delay-s",
            metavar="S",
            help="Delay from the sample to the fin command. Default: one sample period.",
        ),
    ] = None,
    actuator_bandwidth_hz: Annotated[
        float | None,
        typer.Option(
            "--actuator-bandwidth-hz",
            metavar="HZ",
            help="First-order fin servo bandwidth. Default: none (the fin follows at once).",
        ),
    ] = None,
    actuator_rate_limit: Annotated[
        float | None,
        typer.Option(
            "--actuator-rate-limit-deg-s",
            metavar="DEG_S",
            help="Fin servo rate limit, deg/s. Default: none.",
        ),
    ] = None,
    fin_limit: Annotated[
        float | None,
        typer.Option(
            "--fin-limit-deg",
            metavar="DEG",
            help="Fin limit, deg. Default: fin_limit_deg of the log's [controller].",
        ),
    ] = None,
    step_deg: Annotated[
        float | None,
        typer.Option("--step-deg", metavar="DEG", help="Pitch step flown, deg. Default 10."),
    ] = None,
    min_phase_margin: Annotated[
        float | None,
        typer.Option(
            "--min-phase-margin",
            metavar="DEG",
            help="Least sampled phase margin on G3 to recommend a set, deg. Default 45.",
        ),
    ] = None,
    min_gain_margin: Annotated[
        float | None,
        typer.Option(
            "--min-gain-margin",
            metavar="DB",
            help="Least sampled gain margin on G3 to recommend a set, dB. Default 6.",
        ),
    ] = None,
    prefer: Annotated[
        str | None,
        typer.Option(
            "--prefer",
            metavar="robust|nominal",
            help="Gain set tried first. Default: from the fit's verdict.",
        ),
    ] = None,
    samples: Annotated[
        int | None,
        typer.Option(
            "--samples",
            metavar="N",
            help="Models drawn from the fit's uncertainty for the robustness check. Default 200.",
        ),
    ] = None,
    seed: Annotated[
        int | None, typer.Option("--seed", metavar="N", help="Seed of those draws. Default 0.")
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="Design even on a fit flagged untrustworthy.")
    ] = False,
    export: Annotated[
        str | None,
        typer.Option(
            "--export",
            metavar="ros2|px4|toml|json",
            help="Write the recommended gains for the autopilot (with --params-out).",
        ),
    ] = None,
    params_out: Annotated[
        Path | None,
        typer.Option(
            "--params-out",
            metavar="FILE",
            help="File for --export; its suffix (.yaml, .params, .toml, .json) may say which.",
        ),
    ] = None,
    export_gains: Annotated[
        str | None,
        typer.Option(
            "--export-gains",
            metavar="SET",
            help="Export this set instead: nominal, robust or given.",
        ),
    ] = None,
    fin_per_command: Annotated[
        float | None,
        typer.Option(
            "--fin-per-command-deg",
            metavar="DEG",
            help="PX4: the fin deflection at pitch_u = 1, deg.",
        ),
    ] = None,
    ros2_node: Annotated[
        str,
        typer.Option("--ros2-node", metavar="NAME", help="ROS 2: the node of the parameters."),
    ] = "pitch_controller",
    ros2_names: Annotated[
        str,
        typer.Option("--ros2-names", metavar="KP,KD,KI", help="ROS 2: names of the parameters."),
    ] = "kp,kd,ki",
    plots: Annotated[
        Path | None, typer.Option("--plots", metavar="DIR", help="Write PNG figures here.")
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            metavar="FILE",
            help="JSON report. Default: reports/<model stem>.design.json.",
        ),
    ] = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Design nominal (19) and robust (21) PD pitch gains, their margins on both models
    (Table 2), check them in the loop as it will run (sample rate, delay, fin servo and
    limit), and say which to fly. The last line says what to fly and why.

    \b
    Example: auvid design reports/vt475-nominal.fit.json --fin-limit-deg 25 --f0 auto
    Example: auvid design --f0 auto --fin-limit-deg 25 --params-out reports/pitch.params \\
               --fin-per-command-deg 25
    """
    from auvid.errors import DesignError
    from auvid.gains.export import FORMATS, ExportOptions
    from auvid.modelfile import newest_fit_report
    from auvid.pipeline import design as run_design
    from auvid.report.progressline import ProgressLine
    from auvid.report.text import design_summary

    given = _parse_gains(gains) if gains is not None else None
    if export is None and params_out is not None:
        export = EXPORT_SUFFIXES.get(params_out.suffix.lower())
        if export is None:
            raise DesignError(
                f"--params-out {params_out}: give --export ({', '.join(FORMATS)}); the suffix "
                "does not say which"
            )
    if export is not None and export not in FORMATS:
        raise DesignError.bad_value("export", export, f"use one of {', '.join(FORMATS)}")
    if export is not None and params_out is None:
        raise DesignError(f"--export {export}: give --params-out FILE to write it to")
    if export is not None and params_out is not None:
        implied = EXPORT_SUFFIXES.get(params_out.suffix.lower())
        if implied is not None and implied != export:
            want = [k for k, v in EXPORT_SUFFIXES.items() if v == export][0]
            raise DesignError(
                f"--params-out {params_out}: a {params_out.suffix} file reads as {implied}, "
                f"not {export}; name it *{want} (or choose --export {implied})"
            )
    names = tuple(n.strip() for n in ros2_names.split(","))
    if len(names) != 3 or not all(names):
        raise DesignError(f"--ros2-names {ros2_names!r}: give three names, e.g. kp,kd,ki")
    if model is None:
        model = newest_fit_report()
        typer.echo(f"using the newest fit report: {model}", err=True)
    from auvid.output import check_target

    stem = model.name.removesuffix(".json").removesuffix(".fit")
    out = out if out is not None else Path("reports") / f"{stem}.design.json"
    for target, flag in ((out, "--out"), (params_out, "--params-out")):
        if target is not None:
            check_target(target, flag)
    if plots is not None:
        check_target(plots / f"{stem}.design.step.png", "--plots")
    options: dict[str, Any] = {
        "control_rate_hz": rate_hz,
        "delay_s": delay_s,
        "actuator_bandwidth_hz": actuator_bandwidth_hz,
        "actuator_rate_limit_deg_s": actuator_rate_limit,
        "fin_limit_deg": fin_limit,
        "step_deg": step_deg,
        "min_phase_margin_deg": min_phase_margin,
        "min_gain_margin_db": min_gain_margin,
        "prefer": prefer,
        "robustness_samples": samples,
        "seed": seed,
    }
    with ProgressLine(quiet) as progress:
        d = run_design(
            model,
            f0_hz=_parse_f0(f0),
            damping=damping,
            safety=safety,
            given=given,
            force=force,
            progress=progress,
            **options,
        )
    report = d.to_dict()
    text = None
    if export is not None:
        opts = ExportOptions(
            fin_per_command_deg=fin_per_command, ros2_node=ros2_node, ros2_names=names
        )
        text = d.export(export, opts, export_gains)
    files: list[Path] = []
    if plots is not None:
        from auvid.output import write_bytes
        from auvid.report.figureset import design_figures, list_plots, plot_paths

        figs = design_figures(report)
        files = [
            write_bytes(plots / f"{stem}.design.{name}", png, "--plots")
            for name, png in figs.items()
        ]
        list_plots(report, plot_paths(files, out), list(figs.values()))
    if text is not None and params_out is not None:
        from auvid.output import write_text

        write_text(params_out, text, "--params-out")  # staged: written with the report
    _emit(report, out, as_json, design_summary(report), files)
    if text is not None and params_out is not None and not as_json:
        typer.echo(f"wrote {params_out} ({export})")


@app.command(short_help="Fit and design every payload configuration; gates for CI.")
@_friendly
def batch(
    inputs: Annotated[
        list[Path],
        typer.Argument(
            metavar="FILE",
            help="A manifest (TOML with [[configuration]] tables), or log configs that list "
            "their logs.",
        ),
    ],
    out: Annotated[Path, typer.Option("--out", metavar="DIR", help="Output folder.")] = Path(
        "reports/batch"
    ),
    jobs: Annotated[
        int | None,
        typer.Option("--jobs", metavar="N", help="Configurations run at once. Default: the cores."),
    ] = None,
    junit: Annotated[
        Path | None, typer.Option("--junit", metavar="FILE", help="Also write JUnit XML here.")
    ] = None,
    min_phase_margin: Annotated[
        float | None,
        typer.Option(
            "--min-phase-margin",
            metavar="DEG",
            help="Gate: least phase margin, deg, of the flown gains on G3 in the sampled loop.",
        ),
    ] = None,
    max_delta: Annotated[
        float | None,
        typer.Option("--max-delta", metavar="X", help="Gate: largest Delta(G0, G3)."),
    ] = None,
    require_robust_feasible: Annotated[
        bool | None,
        typer.Option("--require-robust-feasible", help="Gate: Proposition 6.1 and (22) must hold."),
    ] = None,
    f0: Annotated[
        str | None,
        typer.Option(
            "--f0",
            metavar="HZ",
            help='Design f0 for every configuration, Hz, or "auto" (see auvid design --help).',
        ),
    ] = None,
    damping: Annotated[
        float | None, typer.Option("--damping", metavar="D", help="Design damping ratio.")
    ] = None,
    safety: Annotated[
        float | None, typer.Option("--safety", metavar="X", help="Robust design safety factor.")
    ] = None,
    plots: Annotated[
        bool,
        typer.Option(
            "--plots/--no-plots",
            help="Write each configuration's figures to --out (the HTML report embeds them).",
        ),
    ] = True,
    executor: Annotated[
        str,
        typer.Option(
            "--executor",
            metavar="process|dask",
            help="process (this machine) or dask (a cluster).",
        ),
    ] = "process",
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler", metavar="ADDR", help="Dask scheduler address, e.g. tcp://host:8786."
        ),
    ] = None,
    quiet: QuietOpt = False,
) -> None:
    """Fit and design every payload configuration in parallel, gate the margins, summarise.

    Writes <name>.fit.json, <name>.design.json (and their figures), summary.json,
    summary.csv and summary.md to --out. Exit codes: 0 every configuration ran and passed
    its gates; 1 some configuration failed to run; 2 refused before any work; 3 some gate
    failed.

    \b
    Example: auvid batch configs/payloads.toml --out reports/batch --junit reports/junit.xml
    Example: auvid batch configs/vt475-nominal.toml configs/vt475-tsa.toml --min-phase-margin 45
    """
    from auvid.batch import exit_code, run_batch, with_overrides, write_outputs
    from auvid.batch.outputs import plan_outputs
    from auvid.batch.progress import BatchProgress
    from auvid.batch.runner import check_executor
    from auvid.config.manifest import read_batch_inputs
    from auvid.output import add_input, commit

    check_executor(executor, scheduler)
    if jobs is not None:
        _bounded("jobs", jobs, "--jobs")
    manifest = read_batch_inputs(inputs)
    for j in manifest.jobs:
        add_input(*j.logs, *([j.config] if j.config else []))
    design_over = {
        k: v
        for k, v in (("f0_hz", _parse_f0(f0)), ("damping", damping), ("safety", safety))
        if v is not None
    }
    gate_over: dict[str, Any] = {}
    if min_phase_margin is not None:
        gate_over["min_phase_margin_deg"] = min_phase_margin
    if max_delta is not None:
        gate_over["max_delta"] = max_delta
    if require_robust_feasible is not None:
        gate_over["require_robust_feasible"] = require_robust_feasible
    manifest = with_overrides(manifest, design_over, gate_over)
    plan_outputs(manifest, out, junit)  # every place checked before any work
    with BatchProgress(len(manifest.jobs), quiet) as progress:
        results = run_batch(
            manifest, jobs, executor, scheduler, progress.started, progress.finished, plots
        )
    write_outputs(results, manifest, out, junit)
    commit()
    code = exit_code(results)
    typer.echo(
        f"wrote {out}/summary.md, summary.csv, summary.json" + (f" and {junit}" if junit else "")
    )
    for r in results:
        if not r.ok:
            typer.echo(f"failed: {r.name}: {r.error}", err=True)
        for g in r.gates:
            if not g.passed:
                typer.echo(f"gate failed: {r.name}: {g.message}", err=True)
    raise typer.Exit(code=code)


@app.command(short_help="One self-contained HTML page for any report.")
@_friendly
def report(
    report_file: Annotated[
        Path,
        typer.Argument(
            metavar="REPORT",
            help="A fit, design, batch (summary.json), inspect, stability or identifiability "
            "report (JSON).",
        ),
    ],
    html: Annotated[
        Path | None,
        typer.Option(
            "--html", metavar="FILE", help="HTML file. Default: beside the report, .html."
        ),
    ] = None,
) -> None:
    """One self-contained HTML page (figures embedded, no network needed) for a report. A
    batch page opens with the overall result and a row per configuration (its verdict, the
    gains it would fly, pass or fail); figures the run wrote are embedded as they are.

    \b
    Example: auvid report reports/batch/summary.json --html reports/batch/index.html
    Example: auvid report reports/vt475-nominal.fit.json
    """
    from auvid.output import check_target, commit, write_text
    from auvid.report.html import render
    from auvid.schemas import load_report

    data = load_report(report_file)  # checked against its schema
    out = html if html is not None else report_file.with_name(report_file.stem + ".html")
    check_target(out, "--html")
    try:
        page = render(data, report_file.parent)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, OverflowError) as e:
        # a report that passes its schema but holds what no auvid writes (the schemas do
        # not pin every value): refused like any other bad input
        raise AuvidError(
            f"{report_file}: holds values auvid cannot render ({type(e).__name__}: {e})"
        ) from None
    write_text(out, page, "--html")
    commit()
    typer.echo(f"wrote {out} ({len(page) // 1024} KiB)")


@app.command(short_help="Make a flight log from a model and a controller.")
@_friendly
def simulate(
    model: Annotated[
        Path, typer.Argument(metavar="MODEL", help="Model JSON or fit report to fly.")
    ],
    out: Annotated[
        Path, typer.Option("--out", metavar="FILE", help="Log to write: .mcap or .csv.")
    ],
    order: Annotated[
        int, typer.Option("--order", metavar="2|3", help="Fly the second- or third-order model.")
    ] = 3,
    kp: Annotated[float, typer.Option("--kp", metavar="KP", help="Controller kp, rad/rad.")] = -2.0,
    kd: Annotated[float, typer.Option("--kd", metavar="KD", help="Controller kd, s.")] = -1.0,
    ki: Annotated[float, typer.Option("--ki", metavar="KI", help="Controller ki, 1/s.")] = 0.0,
    fin_limit: Annotated[
        float | None,
        typer.Option("--fin-limit", metavar="DEG", help="Fin saturation, deg. Default: none."),
    ] = None,
    profile: Annotated[
        str,
        typer.Option("--profile", metavar="NAME", help="steps, doublet, 3211, chirp or multisine."),
    ] = "steps",
    amplitude: Annotated[
        float, typer.Option("--amplitude", metavar="DEG", help="theta_r amplitude, deg.")
    ] = 10.0,
    period: Annotated[
        float, typer.Option("--period", metavar="S", help="Profile period, s.")
    ] = 15.0,
    duration: Annotated[
        float, typer.Option("--duration", metavar="S", help="Log length, s.")
    ] = 180.0,
    rate: Annotated[float, typer.Option("--rate", metavar="HZ", help="Sample rate, Hz.")] = 50.0,
    noise: Annotated[
        str,
        typer.Option(
            "--noise",
            metavar="TH,Q,DE",
            help="Noise SD of theta (deg), q (deg/s), delta (deg).",
        ),
    ] = "0.2,0.5,0.3",
    encoding: Annotated[
        str,
        typer.Option(
            "--encoding",
            metavar="ros2|json",
            help="MCAP messages: ros2 (sensor_msgs/Imu, std_msgs/Float64) or json.",
        ),
    ] = "ros2",
    trim: Annotated[
        float,
        typer.Option("--trim", metavar="DEG", help="Constant fin offset the plant sees, deg."),
    ] = 0.0,
    delay_samples: Annotated[
        int | None,
        typer.Option(
            "--digital",
            metavar="N",
            help="Fly a digital autopilot at the log's rate, N samples from command to fin "
            "(as [controller] sampled = true, delay_samples = N). Default: the continuous law.",
        ),
    ] = None,
    seed: Annotated[
        int, typer.Option("--seed", metavar="N", help="Random seed (deterministic).")
    ] = 0,
) -> None:
    """Make a flight log from a model, a PD/PID controller and a commanded-pitch profile.

    \b
    Example: auvid simulate sample_logs/vt475-nominal.model.json --out /tmp/sim.mcap --seed 1
    """
    from auvid.control import Controller
    from auvid.logs.writers import check_log_target, write_log
    from auvid.modelfile import load_model_file
    from auvid.output import commit
    from auvid.synth import PROFILES, check_samples, synthesize

    if order not in (2, 3):
        raise AuvidError(f"--order {order}: use --order 2 or 3")
    if profile not in PROFILES:
        raise AuvidError(f"--profile {profile!r}: use one of {', '.join(PROFILES)}")
    for flag, key, value in (
        ("--rate", "rate_hz", rate),
        ("--duration", "duration_s", duration),
        ("--period", "period_s", period),
        ("--amplitude", "amplitude_deg", amplitude),
        ("--trim", "trim_deg", trim),
        ("--kp", "kp", kp),
        ("--kd", "kd", kd),
        ("--ki", "ki", ki),
        ("--seed", "seed", seed),
    ):
        _bounded(key, value, flag)
    if fin_limit is not None:
        _bounded("fin_limit_deg", fin_limit, "--fin-limit")
    if kp == 0 and ki == 0:
        raise AuvidError(
            f"--kp {kp:g} --ki {ki:g}: theta_r reaches the fin only through kp and ki, so the "
            "log would show no response to the command; give the gains that fly"
        )
    sd = _noise(noise)
    check_samples(duration, rate, period)
    check_log_target(out, encoding)
    pair = load_model_file(model)
    plant = pair.third_order if order == 3 else pair.second_order
    if plant is None:
        raise AuvidError(f"--order {order}: {model} has no third-order model; use --order 2")
    digital: dict[str, Any] = (
        {} if delay_samples is None else {"sampled": True, "delay_samples": delay_samples}
    )
    try:
        ctl = Controller(
            kp=kp,
            kd=kd,
            ki=ki,
            fin_limit_rad=None if fin_limit is None else math.radians(fin_limit),
            **digital,
        )
    except AuvidError as e:
        if getattr(e, "param", None) == "delay_samples":
            raise AuvidError(f"--digital: {e}") from None
        if fin_limit is not None and digital:
            raise AuvidError(
                "--digital with --fin-limit: a saturating digital loop is not simulated yet; "
                "drop one of them"
            ) from None
        raise
    log = synthesize(
        plant,
        ctl,
        kind=profile,
        amplitude_rad=math.radians(amplitude),
        period_s=period,
        duration_s=duration,
        rate_hz=rate,
        noise_rad=sd,
        trim_rad=math.radians(trim),
        seed=seed,
    )
    controller: dict[str, Any] = {"kp": kp, "kd": kd, "ki": ki, **digital}
    if fin_limit is not None:
        controller["fin_limit_deg"] = fin_limit
    path = write_log(out, log, out.stem, controller, encoding, seed)
    commit()
    typer.echo(f"wrote {path} ({log.t.size} samples at {rate:g} Hz, profile {profile})")
    if path.suffix.lower() == ".csv":  # an MCAP carries its config; a CSV does not
        table = ", ".join(
            f"{k} = {str(v).lower() if isinstance(v, bool) else f'{v:g}'}"
            for k, v in controller.items()
        )
        typer.echo(
            f'to fit it, give a config (unit = "deg") whose [controller] has {table}', err=True
        )


def _noise(text: str) -> tuple[float, float, float]:
    """--noise theta,q,delta (deg, deg/s, deg) as standard deviations in rad and rad/s."""
    usage = f"--noise {text!r}: give three SDs theta,q,delta, e.g. 0.2,0.5,0.3"
    try:
        sd = [float(x) for x in text.split(",")]
    except ValueError:
        raise AuvidError(usage) from None
    if len(sd) != 3:
        raise AuvidError(usage)
    for x in sd:
        _bounded("noise_sd", x, "--noise")
    return (math.radians(sd[0]), math.radians(sd[1]), math.radians(sd[2]))


@analyze_app.command("identifiability", short_help="Rank of the Markov-parameter Jacobian (15).")
@_friendly
def analyze_identifiability(
    vehicle: VehicleArg,
    out: OutOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Rank of the Markov-parameter Jacobian (15) for outputs (q, theta) and (alpha, q, theta),
    and the directions of the parameters that cannot be identified.

    \b
    Example: auvid analyze identifiability configs/vt475-vehicle.toml
    """
    from auvid.analysis.markov import OUTPUTS, identifiability
    from auvid.config import load_vehicle
    from auvid.report.analysisreport import identifiability_report
    from auvid.report.text import identifiability_summary

    name, vp = load_vehicle(vehicle)
    model = vp.model()
    report = identifiability_report(name, [identifiability(model, o) for o in OUTPUTS])
    _emit(report, out, as_json, identifiability_summary(report["results"]))


@analyze_app.command("stability", short_help="Poles, critical a32 and critical speed (17).")
@_friendly
def analyze_stability(
    vehicle: VehicleArg,
    out: OutOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Inherent stability (17): poles, critical a32 and critical speed V0, root locus in a32.

    \b
    Example: auvid analyze stability configs/vt475-vehicle.toml --out reports/stability.json
    """
    from auvid.analysis.stability import stability_analysis
    from auvid.config import load_vehicle
    from auvid.report.analysisreport import stability_report
    from auvid.report.text import stability_summary

    name, vp = load_vehicle(vehicle)
    report = stability_report(name, vp, stability_analysis(vp.model(), vp))
    _emit(report, out, as_json, stability_summary(report))


@app.callback(invoke_without_command=True)
def _root(
    version: Annotated[bool, typer.Option("--version", help="Print the version.")] = False,
) -> None:
    """Identify AUV pitch-axis models from flight logs and design PD pitch controllers.

    \b
    Example: auvid fit sample_logs/vt475-nominal.mcap && auvid design --f0 0.5
    """
    if version:
        from auvid import __version__

        typer.echo(__version__)
        raise typer.Exit()


def main() -> None:
    import warnings

    from auvid.output import install_signal_cleanup
    from auvid.threads import limit_threads_before_import

    limit_threads_before_import()  # before numpy loads: one BLAS thread for tiny matrices
    install_signal_cleanup()
    # A library's warning (an overflow in a rejected candidate, a solver's accuracy note) says
    # nothing a user can act on: what matters reaches them as flags and messages.
    warnings.simplefilter("ignore")
    app()
