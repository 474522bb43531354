"""PD pitch-controller design (section 6): nominal (19), robust (21)-(23), Routh (26), margins.

The control law is delta = -(Kp theta + Kd q) = -Gc(s) theta with Gc(s) = Kp + Kd s. For a
conventional vehicle B31 < 0, so the gains come out negative. Gains are in rad/rad (Kp) and
s (Kd); frequencies in Hz at the edges; angles in degrees at the edges.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvid.analysis.error_model import ErrorModel, error_model
from auvid.analysis.l2 import L2Distance, l2_report
from auvid.errors import DesignError
from auvid.models import SecondOrderModel, ThirdOrderModel

__all__ = [
    "Gains",
    "RobustDesign",
    "RouthCheck",
    "Margins",
    "Design",
    "nominal_gains",
    "robust_gains",
    "routh_check",
    "margins",
    "design",
]

Array = NDArray[np.float64]
PlantModel = SecondOrderModel | ThirdOrderModel


def _cplx_list(z: Any) -> list[list[float]]:
    return [[float(np.real(v)), float(np.imag(v))] for v in z]


@dataclass(frozen=True)
class Gains:
    """PD gains: Kp in rad/rad, Kd in s (rad of fin per rad/s of pitch rate)."""

    Kp: float
    Kd: float

    def to_dict(self) -> dict[str, float]:
        return {"Kp": self.Kp, "Kd": self.Kd}


def _w0(f0_hz: float, damping: float) -> float:
    if not (np.isfinite(f0_hz) and f0_hz > 0):
        raise DesignError(f"--f0 {f0_hz}: the closed-loop natural frequency must be > 0 Hz")
    if not (np.isfinite(damping) and damping > 0):
        raise DesignError(f"--damping {damping}: the damping ratio D must be > 0")
    return 2.0 * math.pi * f0_hz


def nominal_gains(g0: SecondOrderModel, f0_hz: float, damping: float = 1 / math.sqrt(2)) -> Gains:
    """Equation (19): place the second-order closed loop at s^2 + 2 D w0 s + w0^2."""
    w0 = _w0(f0_hz, damping)
    if g0.B31 == 0:
        raise DesignError("B31 = 0: the fin has no effect in this model, no gains exist")
    return Gains(Kp=(g0.A34 + w0**2) / g0.B31, Kd=(g0.A33 + 2 * damping * w0) / g0.B31)


@dataclass(frozen=True)
class RobustDesign:
    """The robust design (21) with gamma_p, gamma_d from (23), and the checks of Prop. 6.1.

    ``gamma_p``/``gamma_d`` are the bounds of (23) times ``safety`` (1: the bound itself, as the
    paper does; > 1 meets the strict inequality with room). ``gains`` is None when (23) cannot
    be evaluated (ze >= 0 or Ke <= 0). ``feasible`` means every assumption and (22) hold.
    """

    gamma_p: float | None
    gamma_d: float | None
    gains: Gains | None
    safety: float
    Ke: float
    assumptions: dict[str, bool]
    condition_22: bool | None
    min_damping: float | None
    min_f0_hz: float | None
    messages: tuple[str, ...]

    @property
    def feasible(self) -> bool:
        return bool(all(self.assumptions.values()) and self.condition_22)

    def to_dict(self) -> dict[str, Any]:
        return {
            "gamma_p": self.gamma_p,
            "gamma_d": self.gamma_d,
            "Kp": self.gains.Kp if self.gains else None,
            "Kd": self.gains.Kd if self.gains else None,
            "feasible": self.feasible,
            "safety": self.safety,
            "Ke": self.Ke,
            "checks": {
                **self.assumptions,
                "Ke_in_0_2": bool(0 < self.Ke < 2),
                "condition_22": self.condition_22,
            },
            "min_damping": self.min_damping,
            "min_f0_hz": self.min_f0_hz,
            "messages": list(self.messages),
        }


def robust_gains(
    em: ErrorModel, f0_hz: float, damping: float = 1 / math.sqrt(2), safety: float = 1.0
) -> RobustDesign:
    """Equations (21)-(23) for the error model ``em``; see :class:`RobustDesign`."""
    w0 = _w0(f0_hz, damping)
    if not (np.isfinite(safety) and safety >= 1.0):
        raise DesignError(f"--safety {safety}: the safety factor must be >= 1 (1 is the bound)")
    g = em.nominal
    Ke = em.Ke
    assumptions = em.assumptions()
    assumptions["Ke_in_0_2"] = bool(0 < Ke < 2)
    msgs: list[str] = []
    names = {
        "dB31_smaller_than_B31": f"|dB31| = {abs(em.dB31):.3g} is not below |B31| = "
        f"{abs(g.B31):.3g}",
        "pe_negative": f"the truncated pole pe = {em.pe:.3g} is not negative",
        "ze_negative": f"the truncated zero ze = {em.ze:.3g} is not negative",
        "Ke_in_0_2": f"Ke = 1 + dB31/B31 = {Ke:.3g} is outside (0, 2)",
    }
    for k, ok in assumptions.items():
        if not ok:
            msgs.append(f"Proposition 6.1 does not apply: {names[k]}")
    if em.ze >= 0 or Ke <= 0:
        msgs.append("(23) cannot be evaluated, no robust gains; see the verified margins instead")
        return RobustDesign(
            None, None, None, safety, Ke, assumptions, None, None, None, tuple(msgs)
        )
    denom = -em.ze * Ke
    gp = safety * (abs(em.pe + 2 * em.ze) * abs(g.A34) + abs(em.pe + em.ze) * abs(em.dA34)) / denom
    gd = safety * (abs(em.pe + 2 * em.ze) * abs(g.A33) + abs(em.pe + em.ze) * abs(em.dA33)) / denom
    gains = Gains(Kp=(g.A34 + w0**2 + gp) / g.B31, Kd=(g.A33 + 2 * damping * w0 + gd) / g.B31)
    need = (1 + 2 * gp / w0**2) / (4 * Ke)
    cond22 = bool(damping**2 > need)
    min_d = math.sqrt(need)
    slack = 4 * Ke * damping**2 - 1
    min_f0 = math.sqrt(2 * gp / slack) / (2 * math.pi) if slack > 0 else None
    if not cond22:
        fix = f"raise the damping to D > {min_d:.4f}"
        if min_f0 is not None:
            fix += f" or f0 to > {min_f0:.4f} Hz"
        else:
            fix += f" (no f0 satisfies (22) at D = {damping:.4g})"
        msgs.append(f"condition (22) fails: D^2 = {damping**2:.4f} <= {need:.4f}; {fix}")
    return RobustDesign(gp, gd, gains, safety, Ke, assumptions, cond22, min_d, min_f0, tuple(msgs))


@dataclass(frozen=True)
class RouthCheck:
    """The closed-loop denominator s^3 + k2 s^2 + k1 s + k0 of (26) and its Routh test."""

    k2: float
    k1: float
    k0: float

    @property
    def stable(self) -> bool:
        return bool(self.k2 > 0 and self.k1 > 0 and self.k0 > 0 and self.k2 * self.k1 > self.k0)

    def to_dict(self) -> dict[str, Any]:
        return {"k2": self.k2, "k1": self.k1, "k0": self.k0, "stable": self.stable}


def routh_check(em: ErrorModel, gains: Gains) -> RouthCheck:
    """Equation (26) for the third-order plant (7) under the PD law."""
    g = em.nominal
    b = g.B31 + em.dB31
    a33, a34 = g.A33 + em.dA33, g.A34 + em.dA34
    return RouthCheck(
        k2=-em.pe - a33 + b * gains.Kd,
        k1=em.pe * a33 - a34 + b * gains.Kp - em.ze * b * gains.Kd,
        k0=em.pe * a34 - em.ze * b * gains.Kp,
    )


@dataclass(frozen=True)
class Margins:
    """Stability margins of the open loop L = Gc G.

    ``gain_margin_db`` is None when it is infinite (no phase crossover); JSON has no infinity.
    ``actuator_bandwidth_hz`` is the gain-crossover frequency of L (Table 2's fa).
    ``peak_sensitivity`` is max |1 / (1 + L(jw))|.
    """

    phase_margin_deg: float | None
    gain_margin_db: float | None
    actuator_bandwidth_hz: float | None
    peak_sensitivity: float
    closed_loop_poles: tuple[complex, ...]

    @property
    def stable(self) -> bool:
        return bool(all(z.real < 0 for z in self.closed_loop_poles))

    def to_dict(self) -> dict[str, Any]:
        return {
            "phase_margin_deg": self.phase_margin_deg,
            "gain_margin_db": self.gain_margin_db,
            "actuator_bandwidth_hz": self.actuator_bandwidth_hz,
            "peak_sensitivity": self.peak_sensitivity,
            "closed_loop_poles": _cplx_list(self.closed_loop_poles),
            "closed_loop_stable": self.stable,
        }


def _peak_sensitivity(num: NDArray[np.floating[Any]], den: NDArray[np.floating[Any]]) -> float:
    """max_w |den / (den + num)|(jw): dense log grid, then refined around the maximum."""
    from scipy.optimize import minimize_scalar

    cl = np.polyadd(den, num)

    def mag(logw: float) -> float:
        s = 1j * 10.0**logw
        return float(abs(np.polyval(den, s) / np.polyval(cl, s)))

    grid = np.linspace(-4, 4, 1601)
    s = 1j * 10.0**grid
    vals = np.abs(np.polyval(den, s) / np.polyval(cl, s))
    i = int(np.argmax(vals))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    res = minimize_scalar(
        lambda x: -mag(x), bounds=(lo, hi), method="bounded", options={"xatol": 1e-10}
    )
    # |S| -> 1 as w -> inf for a strictly proper L, so the supremum is at least 1.
    return float(max(vals[i], -res.fun, 1.0))


def margins(model: PlantModel, gains: Gains) -> Margins:
    """Phase and gain margins, actuator bandwidth, peak sensitivity and closed-loop poles."""
    import control

    num = np.polymul([gains.Kd, gains.Kp], model.num)
    den = model.den
    L = control.tf(num, den)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, _sm, _wpc, wgc, _wms = control.stability_margins(L)
    gm_db = float(20 * np.log10(gm)) if np.isfinite(gm) and gm > 0 else None
    pm_deg = float(pm) if np.isfinite(pm) else None
    fa = float(wgc / (2 * math.pi)) if np.isfinite(wgc) and wgc > 0 else None
    poles = np.roots(np.polyadd(den, num))
    poles = poles[np.lexsort((poles.imag, poles.real))]
    return Margins(
        phase_margin_deg=pm_deg,
        gain_margin_db=gm_db,
        actuator_bandwidth_hz=fa,
        peak_sensitivity=_peak_sensitivity(num, den),
        closed_loop_poles=tuple(complex(z) for z in poles),
    )


@dataclass(frozen=True)
class Verification:
    """Stability of the third-order plant under one gain set, independent of Prop. 6.1."""

    routh: RouthCheck
    closed_loop_poles: tuple[complex, ...]

    @property
    def stable(self) -> bool:
        return bool(all(z.real < 0 for z in self.closed_loop_poles))

    def to_dict(self) -> dict[str, Any]:
        return {
            "routh": self.routh.to_dict(),
            "closed_loop_poles": _cplx_list(self.closed_loop_poles),
            "stable": self.stable,
        }


@dataclass(frozen=True)
class Design:
    """Everything ``auvid design`` reports for one model pair."""

    f0_hz: float
    damping: float
    safety: float
    second_order: SecondOrderModel
    third_order: ThirdOrderModel | None
    nominal: Gains
    robust: RobustDesign | None
    given: Gains | None
    error_model: ErrorModel | None
    l2: L2Distance | None
    margins: dict[str, dict[str, Margins]]
    verification: dict[str, Verification]
    warnings: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        return {
            "settings": {"f0_hz": self.f0_hz, "damping": self.damping, "safety": self.safety},
            "second_order": self.second_order.to_dict(),
            "third_order": self.third_order.to_dict() if self.third_order else None,
            "nominal": self.nominal.to_dict(),
            "robust": self.robust.to_dict() if self.robust else None,
            "given": self.given.to_dict() if self.given else None,
            "error_model": self.error_model.to_dict() if self.error_model else None,
            "l2": self.l2.to_dict() if self.l2 else None,
            "margins": {
                g: {m: v.to_dict() for m, v in per.items()} for g, per in self.margins.items()
            },
            "verification": {g: v.to_dict() for g, v in self.verification.items()},
            "warnings": list(self.warnings),
        }


def design(
    g0: SecondOrderModel,
    g3: ThirdOrderModel | None,
    f0_hz: float,
    damping: float = 1 / math.sqrt(2),
    safety: float = 1.0,
    given: Gains | None = None,
) -> Design:
    """Nominal and robust gains, margins for every gain set on both models, and their checks."""
    nominal = nominal_gains(g0, f0_hz, damping)
    em = error_model(g3, g0) if g3 is not None else None
    robust = robust_gains(em, f0_hz, damping, safety) if em is not None else None
    gain_sets: dict[str, Gains] = {"nominal": nominal}
    if robust is not None and robust.gains is not None:
        gain_sets["robust"] = robust.gains
    if given is not None:
        gain_sets["given"] = given
    models: dict[str, PlantModel] = {"second_order": g0}
    if g3 is not None:
        models["third_order"] = g3
    table = {
        name: {m: margins(model, k) for m, model in models.items()} for name, k in gain_sets.items()
    }
    verification: dict[str, Verification] = {}
    notes: list[str] = []
    if em is not None and g3 is not None:
        for name, k in gain_sets.items():
            poles = table[name]["third_order"].closed_loop_poles
            verification[name] = Verification(routh_check(em, k), poles)
            if not verification[name].stable:
                notes.append(f"{name} gains do not stabilise the third-order model")
        if g0.is_stable() and not g3.is_stable():
            notes.append("the second-order model is stable but the third-order model is not")
    for name, per in table.items():
        if not per["second_order"].stable:
            notes.append(f"{name} gains do not stabilise the second-order model")
    return Design(
        f0_hz=f0_hz,
        damping=damping,
        safety=safety,
        second_order=g0,
        third_order=g3,
        nominal=nominal,
        robust=robust,
        given=given,
        error_model=em,
        l2=l2_report(g0, g3) if g3 is not None else None,
        margins=table,
        verification=verification,
        warnings=tuple(notes),
    )
