"""What a fit produces: each model's fit, the comparison of the two, and how far to trust
them (verdict, flags, hold-out validation).

Thresholds of the verdict and flags (documented in the README too):
  * ``REL_DELTA_SUFFICES``: Delta(G0, G3) / ||G0|| at or below it -> second order suffices;
  * ``REL_DJ_NEGLIGIBLE``: (J2 - J3) / J2 below it -> the log cannot tell the models apart;
  * ``CANCELLATION``: |zero - nearest pole| / |pole| below it -> G3 has a near cancellation;
  * ``POOR_FIT``: a signal whose RMS error exceeds half its RMS is flagged (a wrong sign or
    unit in the config is the usual cause).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from auvid.analysis.decomposition import ErrorModel, Realization
from auvid.analysis.l2 import L2Distance
from auvid.identify.cost import DEG, Cost
from auvid.models import SecondOrderModel, ThirdOrderModel

__all__ = [
    "SIGNAL_NAMES",
    "REL_DELTA_SUFFICES",
    "REL_DJ_NEGLIGIBLE",
    "CANCELLATION",
    "POOR_FIT",
    "ModelFit",
    "Flag",
    "HoldoutScore",
    "Validation",
    "FitResult",
    "verdict",
    "explained",
    "model_flags",
]

SIGNAL_NAMES = ("theta", "q", "delta")
REL_DELTA_SUFFICES = 0.25
REL_DJ_NEGLIGIBLE = 0.02
CANCELLATION = 0.1
POOR_FIT = 0.5


@dataclass(frozen=True)
class ModelFit:
    """One identified model with its cost, per-signal RMS errors and search record.

    ``rms``: theta (deg), q (deg/s) and, closed loop, delta (deg). ``start_costs``: the cost
    each start reached (inf: unusable start). ``stderr`` and ``covariance``: of ``params``,
    from the Jacobian at the optimum. ``trim_deg``: fitted fin offset per log.
    """

    order: int
    params: tuple[float, ...]
    J: float
    rms: tuple[float, ...]
    nfev: int
    converged: bool
    start_costs: tuple[float, ...]
    stderr: tuple[float, ...] | None = None
    trim_deg: tuple[float, ...] | None = None
    covariance: tuple[tuple[float, ...], ...] | None = None

    @property
    def model(self) -> SecondOrderModel | ThirdOrderModel:
        if self.order == 2:
            return SecondOrderModel(*self.params)
        return ThirdOrderModel(*self.params)

    @property
    def param_names(self) -> tuple[str, ...]:
        return ("A33", "A34", "B31") if self.order == 2 else ("b1", "b0", "a2", "a1", "a0")

    def rms_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in zip(SIGNAL_NAMES, self.rms, strict=False)}

    def stderr_dict(self) -> dict[str, float] | None:
        if self.stderr is None:
            return None
        return dict(zip(self.param_names, self.stderr, strict=True))


@dataclass(frozen=True)
class Flag:
    """Something a reader of a fit must know before trusting it.

    ``code`` names the condition (stable across versions, for scripts and for
    :func:`auvid.design`); ``untrustworthy`` marks flags under which the models must not be
    designed on without looking (a design refuses them unless forced).
    """

    code: str
    message: str
    untrustworthy: bool = False

    def __str__(self) -> str:
        return self.message

    def to_dict(self) -> dict[str, Any]:
        return {"code": self.code, "message": self.message, "untrustworthy": self.untrustworthy}


@dataclass(frozen=True)
class HoldoutScore:
    """J and RMS errors of a model on the held-out samples."""

    J: float
    rms: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        return {"J": self.J, "rms": dict(self.rms)}


@dataclass(frozen=True)
class Validation:
    """Hold-out validation: the models fitted on the first samples, scored on the rest."""

    fraction: float
    fit_samples: int
    holdout_samples: int
    second_order: HoldoutScore | None
    third_order: HoldoutScore | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "fraction": self.fraction,
            "fit_samples": self.fit_samples,
            "holdout_samples": self.holdout_samples,
            "second_order": self.second_order.to_dict() if self.second_order else None,
            "third_order": self.third_order.to_dict() if self.third_order else None,
        }


@dataclass(frozen=True)
class FitResult:
    """Both fits, what lies between them, and how far to trust them.

    ``explained``: per signal, the share of the logged motion the third-order model
    reproduces (1 - RMS error / RMS of the signal). ``fit_s``: compute time of the fit.
    """

    second: ModelFit
    third: ModelFit
    error_model: ErrorModel | None
    realization: Realization | None
    l2: L2Distance
    verdict: str
    flags: tuple[Flag, ...]
    validation: Validation | None
    tau_s: float
    fit_s: float
    explained: dict[str, float] = field(default_factory=dict)


def explained(cost: Cost, fit: ModelFit) -> dict[str, float]:
    """Per signal, 1 - RMS error / RMS of the signal about its mean: the share of the logged
    motion the model reproduces (1 is perfect, 0 no better than a constant)."""
    out = {}
    for i, err in enumerate(fit.rms):
        sig = float(np.std(cost.measured[i])) * DEG
        out[SIGNAL_NAMES[i]] = float(1.0 - err / sig) if sig > 0 else 0.0
    return out


def verdict(J2: float, J3: float, l2: L2Distance) -> str:
    """Which model to design on, from Delta(G0, G3) / ||G0|| and the improvement in J."""
    rel_d = l2.delta / l2.G0 if l2.G0 and math.isfinite(l2.delta) else math.inf
    rel_j = (J2 - J3) / J2 if J2 > 0 else 0.0
    facts = f"Delta/||G0|| = {rel_d:.2f}, J improves {100 * rel_j:.1f} % ({J2:.3f} -> {J3:.3f} deg)"
    if rel_d <= REL_DELTA_SUFFICES:
        return f"second-order model suffices: G0 is close to G3 in L2 ({facts})"
    if rel_j < REL_DJ_NEGLIGIBLE:
        return (
            f"models differ but the flight cannot tell them apart ({facts}): fly the robust "
            "gains, which cover the error model, or log a richer manoeuvre"
        )
    return (
        f"second-order model does not suffice ({facts}): design on the error model (robust "
        "gains) and check the third-order margins"
    )


def model_flags(
    second: ModelFit, third: ModelFit, quality: dict[str, float], has_error_model: bool
) -> list[Flag]:
    """What a reader of the fit must know before trusting it."""
    flags = []
    g3 = third.model
    if not has_error_model:
        flags.append(Flag("no_finite_zero", "third-order model has no finite zero: no error model"))
    poles, zeros = g3.poles(), g3.zeros()
    if zeros.size and poles.size:
        gap = float(np.min(np.abs(poles - zeros[0])) / max(np.min(np.abs(poles)), 1e-12))
        if gap < CANCELLATION:
            flags.append(
                Flag(
                    "near_cancellation",
                    f"near pole-zero cancellation in G3 (zero {zeros[0].real:.3f}, gap "
                    f"{gap:.3f}): the third mode is not identifiable from this log and says "
                    "nothing new",
                )
            )
    if not second.converged or not third.converged:
        flags.append(Flag("search_limit", "a Nelder-Mead search stopped at its evaluation limit"))
    if not g3.is_stable():
        flags.append(Flag("unstable_g3", "identified third-order model is unstable", True))
    poor = [k for k, v in quality.items() if v < POOR_FIT]
    if poor:
        flags.append(
            Flag(
                "explains_little",
                f"the third-order model explains little of {', '.join(poor)} (under "
                f"{100 * POOR_FIT:.0f} % of its RMS): check the controller's gains, their signs "
                "and units in [controller], and the signals' units and signs in [signals]",
                True,
            )
        )
    return flags
