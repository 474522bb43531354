"""A battery of simulated pitch-axis flights for the fit: AUV-like and aircraft-like plants,
slow lightly damped and fast modes, open-loop unstable pairs, near cancellations, initial
attitude and rate, fin trim, PD, PID and open loop, white and coloured noise, a sampled
(zero-order-hold) controller, several manoeuvres.

Each case is a plant in state space with outputs [q, theta] (some of fourth order, so no
fitted model is exact), a controller and a manoeuvre; :func:`make_log` simulates it
deterministically. ``make_reference.py`` fits each with a dense multistart (the reference
J); ``tests/identify/test_battery.py`` checks that the default fit reaches it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from auvid.config import FitSettings, LogConfig
from auvid.control import Controller
from auvid.logs.flightlog import FlightLog
from auvid.models import StateSpaceMatrices, ThirdOrderModel
from auvid.simulate import simulate
from auvid.synth import profile

DEG = math.pi / 180.0


def tf_plant(num: list[float], den: list[float]) -> StateSpaceMatrices:
    """theta/delta = num/den (den monic, any order >= 2; num of lower order) with outputs
    [q, theta]: a controllable canonical form whose theta is the output, q its derivative."""
    scale = float(den[0])
    den_a = np.asarray(den, float) / scale
    num_a = np.asarray(num, float) / scale
    n = den_a.size - 1
    A = np.zeros((n, n))
    A[0, :] = -den_a[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    c = np.zeros(n)
    c[n - num_a.size :] = num_a  # theta = c x (states: derivatives of one common signal)
    # q = d theta / dt = c A x + c B delta; c B = 0 when num has degree < n - 1
    cq = c @ A
    dq = float(c @ B[:, 0])
    if abs(dq) > 0:
        raise ValueError("theta/delta must have relative degree >= 2 so that q has no feedthrough")
    return StateSpaceMatrices(A=A, B=B, C=np.vstack([cq, c]), D=np.zeros((2, 1)))


@dataclass(frozen=True)
class Case:
    name: str
    num: tuple[float, ...]
    den: tuple[float, ...]
    controller: Controller
    kind: str = "steps"  # theta_r profile closed loop, delta profile open loop
    amplitude_deg: float = 10.0
    period_s: float = 15.0
    duration_s: float = 120.0
    rate_hz: float = 50.0
    noise: tuple[float, float, float] = (0.2, 0.5, 0.3)  # deg, deg/s, deg
    ar: float = 0.0  # AR(1) coefficient of the measurement noise (coloured when > 0)
    theta0_deg: float = 3.0
    q0_dps: float = 0.0
    trim_deg: float = 0.0
    sampled: bool = False  # controller evaluated at the samples, fin held between them
    seed: int = 0
    fit: FitSettings = field(default_factory=FitSettings)


PD = Controller(kp=-1.0, kd=-0.5)
OPEN = Controller(closed_loop=False)


def _pair(w: float, z: float) -> list[float]:
    return [1.0, 2 * z * w, w * w]


def _den(*factors: list[float]) -> tuple[float, ...]:
    d = np.array([1.0])
    for f in factors:
        d = np.polymul(d, f)
    return tuple(float(x) for x in d)


CASES: tuple[Case, ...] = (
    Case("auv-paper", (-1.35, -2.77), (1.0, 2.30, 1.74, 0.35), PD, seed=1),
    Case(
        "auv-hidden-light-mode",
        (-1.84, -1.84),
        _den([1.0, 0.5], _pair(0.74, 0.3)),
        PD,
        seed=2,
    ),
    Case("auv-slow-extra-mode", (-1.64, -0.36), _den([1.0, 0.1], _pair(0.55, 0.6)), PD, seed=3),
    Case(
        "phugoid-open-loop",
        (-0.9, -0.45),
        _den([1.0, 2.0], _pair(0.14, 0.14)),
        OPEN,
        kind="doublet",
        amplitude_deg=3.0,
        period_s=6.0,
        duration_s=60.0,
        rate_hz=10.0,
        seed=4,
    ),
    Case(
        "aircraft-short-period",
        (-12.0, -6.0),
        _den([1.0, 0.3], _pair(4.0, 0.5)),
        Controller(kp=-0.8, kd=-0.2),
        kind="3211",
        period_s=7.0,
        duration_s=60.0,
        seed=5,
    ),
    Case(
        "fast-real-pole-20",
        (-40.0, -40.0),
        _den([1.0, 20.0], _pair(1.0, 0.7)),
        PD,
        seed=6,
    ),
    Case(
        "open-loop-unstable-pair",
        (-2.0, -2.4),
        _den([1.0, -0.3], [1.0, 1.2], [1.0, 3.0]),
        Controller(kp=-2.5, kd=-1.2),
        seed=7,
    ),
    Case(
        "near-cancellation",
        (-1.5, -1.5),
        _den([1.0, 1.05], _pair(0.6, 0.7)),
        PD,
        seed=8,
    ),
    Case(
        "initial-attitude-and-rate",
        (-1.35, -2.77),
        (1.0, 2.30, 1.74, 0.35),
        PD,
        theta0_deg=8.0,
        q0_dps=5.0,
        seed=9,
    ),
    Case(
        "fin-trim",
        (-1.35, -2.77),
        (1.0, 2.30, 1.74, 0.35),
        PD,
        trim_deg=1.5,
        seed=10,
        fit=FitSettings(estimate_trim=True),
    ),
    Case(
        "pid",
        (-1.35, -2.77),
        (1.0, 2.30, 1.74, 0.35),
        Controller(kp=-1.0, kd=-0.5, ki=-0.2),
        seed=11,
    ),
    Case(
        "open-loop-multisine",
        (-1.2, -1.0),
        _den([1.0, 0.8], _pair(1.2, 0.4)),
        OPEN,
        kind="multisine",
        amplitude_deg=4.0,
        period_s=40.0,
        duration_s=90.0,
        seed=12,
    ),
    Case("chirp", (-1.35, -2.77), (1.0, 2.30, 1.74, 0.35), PD, kind="chirp", seed=13),
    Case(
        "high-noise",
        (-1.64, -0.36),
        _den([1.0, 0.1], _pair(0.55, 0.6)),
        PD,
        noise=(1.0, 2.0, 1.0),
        seed=14,
    ),
    Case(
        "low-rate-10hz",
        (-1.84, -1.84),
        _den([1.0, 0.5], _pair(0.74, 0.3)),
        PD,
        rate_hz=10.0,
        duration_s=180.0,
        seed=15,
    ),
    Case(
        "fourth-order-phugoid-and-short-period",
        (-8.0, -6.0, -0.4),
        _den(_pair(3.0, 0.45), _pair(0.12, 0.08)),
        Controller(kp=-0.6, kd=-0.15),
        kind="doublet",
        period_s=10.0,
        duration_s=120.0,
        seed=16,
    ),
    Case(
        "coloured-noise",
        (-1.35, -2.77),
        (1.0, 2.30, 1.74, 0.35),
        PD,
        ar=0.95,
        seed=17,
    ),
    Case(
        "sampled-controller-20hz",
        (-12.0, -6.0),
        _den([1.0, 0.3], _pair(4.0, 0.5)),
        Controller(kp=-0.8, kd=-0.2),
        rate_hz=20.0,
        sampled=True,
        seed=18,
    ),
    Case(
        "lightly-damped-short-period",
        (-9.0, -4.0),
        _den([1.0, 0.5], _pair(3.0, 0.1)),
        Controller(kp=-0.3, kd=-0.05),
        kind="doublet",
        amplitude_deg=5.0,
        period_s=8.0,
        duration_s=60.0,
        seed=19,
    ),
    Case(
        "strong-fin",
        (-20.0, -30.0),
        _den([1.0, 1.6], _pair(0.9, 0.7)),
        Controller(kp=-0.2, kd=-0.08),
        seed=20,
    ),
    Case(
        "slow-real-extra-mode-open-loop",
        (-1.0, -0.05),
        _den([1.0, 0.04], _pair(0.8, 0.5)),
        OPEN,
        kind="3211",
        amplitude_deg=3.0,
        period_s=14.0,
        duration_s=120.0,
        seed=21,
    ),
    Case(
        "pid-with-rate-and-attitude",
        (-1.64, -0.36),
        _den([1.0, 0.1], _pair(0.55, 0.6)),
        Controller(kp=-1.5, kd=-0.6, ki=-0.3),
        theta0_deg=-6.0,
        q0_dps=-4.0,
        seed=22,
    ),
)


def _noise(rng: np.random.Generator, sd: np.ndarray, n: int, ar: float) -> np.ndarray:
    e = rng.standard_normal((3, n))
    if ar > 0:
        for k in range(1, n):
            e[:, k] = ar * e[:, k - 1] + math.sqrt(1 - ar * ar) * e[:, k]
    return sd[:, None] * e


def _sampled_loop(plant: StateSpaceMatrices, ctl: Controller, u: np.ndarray, x0, h: float):
    """The plant under a controller evaluated at the samples, the fin held between them."""
    from auvid.control.loop import discretise

    Ad, Bd = discretise(plant.A, plant.B, h)
    x = np.array(x0, float)
    xi = 0.0
    out = np.empty((3, u.size))
    for k in range(u.size):
        q, th = plant.C @ x
        e = th - u[k]
        d = -(ctl.kp * e + ctl.kd * q + ctl.ki * xi)
        out[:, k] = th, q, d
        xi += h * e
        x = Ad @ x + Bd[:, 0] * d
    return out


def make_log(case: Case) -> FlightLog:
    """The case's flight, deterministic for its seed."""
    rng = np.random.default_rng(case.seed)
    n = int(round(case.duration_s * case.rate_hz)) + 1
    h = 1.0 / case.rate_hz
    t = np.arange(n) * h
    u = profile(case.kind, t, case.amplitude_deg * DEG, case.period_s, rng)
    plant = tf_plant(list(case.num), list(case.den))
    # initial state with theta0 and q0: solve C x0 = [q0, theta0] in the least-norm sense
    x0p = np.linalg.lstsq(plant.C, np.array([case.q0_dps, case.theta0_deg]) * DEG, rcond=None)[0]
    trim = case.trim_deg * DEG  # the plant sees the commanded fin plus this
    ctl = case.controller
    if ctl.closed_loop:
        if case.sampled:
            y = _sampled_loop(plant, ctl, u, x0p, h)
        else:
            xi0 = [-ctl.kp * case.theta0_deg * DEG / ctl.ki] if ctl.ki else []
            y = simulate(plant, ctl, u, np.concatenate([x0p, xi0]), h, trim)
        theta_r = u
        delta = y[2]
    else:
        delta = u
        y = simulate(plant, ctl, u + trim, x0p, h)
        theta_r = None
    sd = np.array(case.noise) * DEG
    noisy = y[:2] + _noise(rng, sd, n, case.ar)[:2]
    dn = delta + _noise(rng, sd, n, case.ar)[2]
    cfg = LogConfig(name=case.name, controller=ctl, fit=case.fit, source="battery")
    return FlightLog(
        path=case.name,
        format="simulated",
        t=t,
        theta=noisy[0],
        q=noisy[1],
        delta=dn,
        theta_r=theta_r,
        rate_hz=case.rate_hz,
        config=cfg,
        config_source="battery",
    )


def truth_third_order(case: Case) -> ThirdOrderModel | None:
    """The plant as a canonical third-order model, when it is one."""
    if len(case.den) != 4:
        return None
    return ThirdOrderModel.from_tf(list(case.num), list(case.den))
