"""The ``auvid`` command line: parse, call one library function, print.

Errors a user can cause are :class:`auvid.errors.AuvidError`; they are caught once here
(:func:`_friendly`) and become a one-line message on stderr with exit code 2.
"""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer

from auvid.errors import AuvidError

__all__ = ["app", "main"]

app = typer.Typer(
    name="auvid",
    help="Identify AUV pitch-axis models from flight logs and design PD pitch controllers.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)
analyze_app = typer.Typer(
    help="Analyses of a physical parameter set: identifiability (15) and stability (17).",
    no_args_is_help=True,
)
app.add_typer(analyze_app, name="analyze")

F = TypeVar("F", bound=Callable[..., Any])


def _friendly(fn: F) -> F:
    """Turn an AuvidError into ``auvid: error: ...`` and exit code 2."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except AuvidError as e:
            msg = " ".join(str(e).split())
            typer.echo(f"auvid: error: {msg}", err=True)
            raise typer.Exit(code=2) from None

    return wrapper  # type: ignore[return-value]


def _emit(report: dict[str, Any], out: Path | None, as_json: bool, summary: Any) -> None:
    """Write ``report`` to ``out`` (atomically), print JSON alone or the human summary."""
    from auvid.report.jsonio import to_json, write_json_atomic
    from auvid.report.text import print_renderable

    if out is not None:
        write_json_atomic(out, report)
    if as_json:
        sys.stdout.write(to_json(report))
    else:
        print_renderable(summary)
        if out is not None:
            typer.echo(f"wrote {out}")


def _parse_gains(text: str) -> Any:
    from auvid.design import Gains
    from auvid.errors import DesignError

    parts = text.split(",")
    try:
        kp, kd = (float(p) for p in parts)
    except ValueError:
        raise DesignError(
            f"--gains {text!r}: give Kp,Kd as two numbers, e.g. --gains=-5.22,-1.91"
        ) from None
    if not (math.isfinite(kp) and math.isfinite(kd)):
        raise DesignError(f"--gains {text!r}: gains must be finite")
    return Gains(Kp=kp, Kd=kd)


@app.command()
@_friendly
def design(
    model: Annotated[
        Path | None,
        typer.Argument(help="Model JSON or fit report. Default: the newest reports/*.fit.json."),
    ] = None,
    f0: Annotated[float, typer.Option("--f0", help="Closed-loop natural frequency f0, Hz.")] = 0.5,
    damping: Annotated[float, typer.Option("--damping", help="Closed-loop damping ratio D.")] = 1
    / math.sqrt(2),
    gains: Annotated[
        str | None,
        typer.Option("--gains", help="Also report margins of these gains: Kp,Kd (rad/rad, s)."),
    ] = None,
    safety: Annotated[
        float, typer.Option("--safety", help="Factor >= 1 on gamma_p, gamma_d of (23).")
    ] = 1.0,
    out: Annotated[Path | None, typer.Option("--out", help="Write the JSON report here.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print only the JSON report.")] = False,
) -> None:
    """Design nominal and robust PD pitch gains and report their margins on both models.

    Example: auvid design sample_logs/vt475-nominal.model.json --f0 0.5 --gains=-5.22,-1.91
    """
    from auvid.design import design as run_design
    from auvid.modelfile import load_model_file, newest_fit_report
    from auvid.report.jsonio import envelope
    from auvid.report.text import design_summary

    given = _parse_gains(gains) if gains is not None else None
    if model is None:
        model = newest_fit_report()
        typer.echo(f"using the newest fit report: {model}", err=True)
    pair = load_model_file(model)
    d = run_design(pair.second_order, pair.third_order, f0, damping, safety, given)
    report = envelope("design", {"model": pair.to_dict(), **d.to_dict()})
    _emit(report, out, as_json, design_summary(report))


@analyze_app.command("identifiability")
@_friendly
def analyze_identifiability(
    vehicle: Annotated[Path, typer.Argument(help="Vehicle parameter file (TOML, [vehicle]).")],
    out: Annotated[Path | None, typer.Option("--out", help="Write the JSON report here.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print only the JSON report.")] = False,
) -> None:
    """Rank of the Markov-parameter Jacobian (15) for outputs (q, theta) and (alpha, q, theta).

    Example: auvid analyze identifiability configs/vt475-vehicle.toml
    """
    from auvid.analysis.identifiability import OUTPUTS, identifiability
    from auvid.config import load_vehicle
    from auvid.report.jsonio import envelope
    from auvid.report.text import identifiability_summary

    name, vp = load_vehicle(vehicle)
    model = vp.model()
    results = [identifiability(model, o).to_dict() for o in OUTPUTS]
    report = envelope("identifiability", {"vehicle": name, "results": results})
    _emit(report, out, as_json, identifiability_summary(results))


@analyze_app.command("stability")
@_friendly
def analyze_stability(
    vehicle: Annotated[Path, typer.Argument(help="Vehicle parameter file (TOML, [vehicle]).")],
    out: Annotated[Path | None, typer.Option("--out", help="Write the JSON report here.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print only the JSON report.")] = False,
) -> None:
    """Inherent stability (17): poles, critical a32 and critical speed V0, root locus in a32.

    Example: auvid analyze stability configs/vt475-vehicle.toml --out reports/stability.json
    """
    from auvid.analysis.stability import stability_analysis
    from auvid.config import load_vehicle
    from auvid.report.jsonio import envelope
    from auvid.report.text import stability_summary

    name, vp = load_vehicle(vehicle)
    s = stability_analysis(vp.model(), vp).to_dict()
    report = envelope("stability", {"vehicle": name, "vehicle_parameters": vp.to_dict(), **s})
    _emit(report, out, as_json, stability_summary(s))


@app.callback(invoke_without_command=True)
def _root(
    version: Annotated[bool, typer.Option("--version", help="Print the version.")] = False,
) -> None:
    """auvid: in-situ pitch-axis identification and PD design for AUVs.

    Example: auvid fit sample_logs/vt475-nominal.mcap && auvid design --f0 0.5
    """
    if version:
        from auvid import __version__

        typer.echo(__version__)
        raise typer.Exit()


def main() -> None:
    app()
