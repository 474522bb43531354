"""``auvid analyze identifiability|stability VEHICLE``: analyses of a physical parameter set."""

from __future__ import annotations

from auvid.cli.app import analyze_app, command
from auvid.cli.exits import emit
from auvid.cli.options import JsonOpt, ReportOutOpt, VehicleArg

__all__ = ["identifiability", "stability"]


@command(analyze_app, "identifiability", short_help="Rank of the Markov-parameter Jacobian (15).")
def identifiability(
    vehicle: VehicleArg, out: ReportOutOpt = None, as_json: JsonOpt = False
) -> None:
    """Rank of the Markov-parameter Jacobian (15) for outputs (q, theta) and (alpha, q, theta),
    and the directions of the parameters that cannot be identified.

    \b
    Example: auvid analyze identifiability configs/vt475-vehicle.toml
    """
    from auvid.analysis.markov import OUTPUTS
    from auvid.analysis.markov import identifiability as rank
    from auvid.config import load_vehicle
    from auvid.report.analysisreport import identifiability_report
    from auvid.report.text import identifiability_summary

    name, vp = load_vehicle(vehicle)
    model = vp.model()
    report = identifiability_report(name, [rank(model, o) for o in OUTPUTS])
    emit(report, out, as_json, identifiability_summary(report["results"]))


@command(analyze_app, "stability", short_help="Poles, critical a32 and critical speed (17).")
def stability(vehicle: VehicleArg, out: ReportOutOpt = None, as_json: JsonOpt = False) -> None:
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
    emit(report, out, as_json, stability_summary(report))
