"""Closing the loop of Figure 9 around a plant, for any law.

The plant (x' = A x + B fin, outputs [q, theta] as auvid's models give them) and the law
(:mod:`auvid.control.law`, on w = [theta_r, theta, q]) make one linear system from theta_r
to [theta, q, fin]:

- a **continuous** law closes a continuous loop, state [plant, law];
- a **discrete** law sees the plant sampled at its loop period h with the fin held (zero-
  order hold) and its command delayed by m + f ticks (:func:`discrete_plants`; exact for any
  fraction f, with an optional first-order fin servo), state [plant (servo), commands in
  flight, law].

Every array may carry a leading axis of plants (a batch of candidates closed at once). The
actuator (servo bandwidth and rate limit) is the loop's, not the law's: :class:`Actuator`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from auvid.control.law import THETA, THETA_R, Law, LawMatrices
from auvid.linalg import expm

__all__ = [
    "Actuator",
    "ClosedLoop",
    "DiscretePlant",
    "continuous_loops",
    "discretise",
    "split_delay",
    "discrete_plants",
    "close_discrete",
    "lift",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Actuator:
    """The fin servo: first order 1 / (1 + s / (2 pi f)) at ``bandwidth_hz`` (None: the fin
    follows its command at once), slewing at most ``rate_limit_rad_s`` (None: no limit)."""

    bandwidth_hz: float | None = None
    rate_limit_rad_s: float | None = None


@dataclass(frozen=True)
class ClosedLoop:
    """z' = A z + B u, y = C z + D u with u = theta_r (closed loop) or delta (open loop).

    Outputs y are [theta, q, delta] closed loop and [theta, q] open loop; z is the plant state
    followed by the law's."""

    A: Array
    B: Array
    C: Array
    D: Array


def continuous_loops(Ap: Array, Bp: Array, Cp: Array, law: Law) -> ClosedLoop:
    """The continuous loop a continuous ``law`` closes around plants given by their matrices
    (outputs [q, theta]), with or without a leading axis of plants. An open loop (no law) is
    the plant from delta to [theta, q]."""
    lead = Ap.shape[:-2]
    cq, cth = Cp[..., 0:1, :], Cp[..., 1:2, :]
    if not law.closed_loop:
        return ClosedLoop(Ap, Bp, np.concatenate([cth, cq], axis=-2), np.zeros((*lead, 2, 1)))
    m = law.matrices(None)
    sf = law.fin_per_command_rad
    dr, dth, dq = (sf * float(m.D[0, i]) for i in range(3))
    k = dth * cth + dq * cq  # the fin's feedback from the plant: delta = k x + dr theta_r + ...
    n, nl = Ap.shape[-1], m.states
    D = np.zeros((*lead, 3, 1))
    D[..., 2, 0] = dr
    if nl == 0:
        C = np.concatenate([cth, cq, k], axis=-2)
        return ClosedLoop(Ap + Bp @ k, Bp * dr, C, D)
    A = np.zeros((*lead, n + nl, n + nl))
    A[..., :n, :n] = Ap + Bp @ k
    A[..., :n, n:] = Bp @ (sf * m.C)
    A[..., n:, :n] = m.B[:, THETA : THETA + 1] @ cth + m.B[:, THETA + 1 :] @ cq
    A[..., n:, n:] = m.A
    B = np.concatenate([Bp * dr, np.broadcast_to(m.B[:, :1], (*lead, nl, 1))], axis=-2)
    C = np.zeros((*lead, 3, n + nl))
    C[..., 0, :n], C[..., 1, :n] = cth[..., 0, :], cq[..., 0, :]
    C[..., 2, :n], C[..., 2, n:] = k[..., 0, :], sf * m.C[0]
    return ClosedLoop(A, B, C, D)


def discretise(A: Array, B: Array, h: float) -> tuple[Array, Array]:
    """Ad = e^(A h) and Bd = int_0^h e^(A s) ds B (zero-order hold), B with any columns;
    A and B may carry a leading batch axis."""
    n, m = A.shape[-1], B.shape[-1]
    M = np.zeros((*A.shape[:-2], n + m, n + m))
    M[..., :n, :n] = A * h
    M[..., :n, n:] = B * h
    E = expm(M)
    return E[..., :n, :n], E[..., :n, n:]


def split_delay(d: float) -> tuple[int, float]:
    """Whole ticks m and fraction f of a delay of d ticks; f within 1e-9 of a whole tick is
    rounded to it (a delay of 0.02 s at 50 Hz is one tick, not 0.999...)."""
    m = math.floor(d)
    f = d - m
    if f > 1 - 1e-9:
        m, f = m + 1, 0.0
    elif f < 1e-9:
        f = 0.0
    return m, f


@dataclass(frozen=True)
class DiscretePlant:
    """z[j+1] = A z[j] + B c[j], [theta, q][j] = C z[j]: the plant the law sees, from the
    fin command c[j] (rad) to the samples; z is the plant (and servo) state followed by the
    commands still on their way. ``applied``: the row over z of the fin command in effect at
    the tick (None: the command of the tick itself). ``Gamma``: the plant's input column over
    a whole tick (where a constant fin offset enters). Arrays may carry a batch axis."""

    A: Array
    B: Array
    C: Array
    h: float
    applied: Array | None
    Gamma: Array


def with_actuator(
    A: Array, B: Array, C: Array, actuator: Actuator | None
) -> tuple[Array, Array, Array]:
    """(A, B, C) from the fin command to [theta, q] (C's rows theta, q from the plant's [q,
    theta]), the servo state last when it has a bandwidth."""
    Ct = np.concatenate([C[..., 1:2, :], C[..., 0:1, :]], axis=-2)
    if actuator is None or actuator.bandwidth_hz is None:
        return A, B, Ct
    wa = 2.0 * math.pi * actuator.bandwidth_hz
    lead, n = A.shape[:-2], A.shape[-1]
    Aa = np.zeros((*lead, n + 1, n + 1))
    Aa[..., :n, :n], Aa[..., :n, n:], Aa[..., n, n] = A, B, -wa
    Ba = np.zeros((*lead, n + 1, 1))
    Ba[..., n, 0] = wa
    return Aa, Ba, np.concatenate([Ct, np.zeros((*lead, 2, 1))], axis=-1)


def _each(A: Array, B: Array, T: float) -> tuple[Array, Array]:
    """:func:`discretise` of each plant of a batch on its own: each at the Pade degree its
    own norm needs, so that a plant's discretisation does not depend on its batch-mates."""
    if A.ndim == 2:
        return discretise(A, B, T)
    pairs = [discretise(a, b, T) for a, b in zip(A, B, strict=True)]
    return np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])


def discrete_plants(
    A: Array, B: Array, C: Array, h: float, delay: float, actuator: Actuator | None = None
) -> DiscretePlant:
    """The exact discrete plant of a loop with period ``h`` and a delay of ``delay`` ticks.

    The plant input over one period [jh, (j+1)h) is exact for any delay tau = (m + f) h:
    the command of tick j - m - 1 until jh + f h, then that of tick j - m. With Phi(T) =
    e^(A T) and Gamma(T) = int_0^T e^(A s) ds B,

        x[j+1] = Phi(h) x[j] + Gamma((1 - f) h) c[j-m] + Phi((1 - f) h) Gamma(f h) c[j-m-1],

    and the past commands become states (a delay of whole ticks is z^-m)."""
    A, B, C = with_actuator(A, B, C, actuator)
    lead, n = A.shape[:-2], A.shape[-1]
    m, f = split_delay(delay)
    nb = m + (1 if f > 0 else 0)  # commands on their way: c[j-1] .. c[j-nb]
    Phi, G_full = _each(A, B, h)
    if f > 0:
        Phi_late, G0 = _each(A, B, (1.0 - f) * h)
    else:
        G0 = G_full
    N = n + nb
    Ad = np.zeros((*lead, N, N))
    Bd = np.zeros((*lead, N, 1))
    Ad[..., :n, :n] = Phi
    # c[j-m]: the input itself when m = 0, else buffer slot m (c[j-k] is at n + k - 1)
    if m == 0:
        Bd[..., :n, :] += G0
    else:
        Ad[..., :n, n + m - 1 : n + m] += G0
    if f > 0:
        _, G_early = _each(A, B, f * h)
        Ad[..., :n, n + m : n + m + 1] += Phi_late @ G_early  # c[j-m-1]
    if nb:
        Bd[..., n, 0] = 1.0
        for k in range(1, nb):
            Ad[..., n + k, n + k - 1] = 1.0
    applied = None
    if nb:  # the command in effect at the tick: c[j-m-1] with a fraction, else c[j-m]
        applied = np.zeros(N)
        applied[n + (m if f > 0 else m - 1)] = 1.0
    Cd = np.concatenate([C, np.zeros((*lead, 2, nb))], axis=-1)
    return DiscretePlant(Ad, Bd, Cd, h, applied, G_full)


def close_discrete(
    dp: DiscretePlant, m: LawMatrices, fin_per_command: float, trim: bool = False
) -> tuple[Array, Array, Array, Array]:
    """(Ad, Bd, C, D) of the loop a discrete law ``m`` closes around ``dp``, from theta_r
    (and with ``trim`` a constant fin offset the plant sees) to [theta, q, fin] at the ticks,
    the fin being the command in effect at the tick. State: the plant's (and servo's), the
    law's, then the commands in flight, newest first."""
    lead, N, nl = dp.A.shape[:-2], dp.A.shape[-1], m.states
    sf = fin_per_command
    Cth, Cq = dp.C[..., 0:1, :], dp.C[..., 1:2, :]
    dr, dth, dq = (sf * float(m.D[0, i]) for i in range(3))
    k = dth * Cth + dq * Cq  # the command's feedback from the plant, (..., 1, N)
    nz, ni = N + nl, 2 if trim else 1
    Ad = np.zeros((*lead, nz, nz))
    Bd = np.zeros((*lead, nz, ni))
    C = np.zeros((*lead, 3, nz))
    D = np.zeros((*lead, 3, ni))
    Ad[..., :N, :N] = dp.A + dp.B @ k
    Bd[..., :N, 0:1] = dp.B * dr
    if nl:
        Ad[..., :N, N:] = dp.B @ (sf * m.C)
        Ad[..., N:, :N] = m.B[:, THETA : THETA + 1] @ Cth + m.B[:, THETA + 1 :] @ Cq
        Ad[..., N:, N:] = m.A
        Bd[..., N:, 0] = m.B[:, THETA_R]
    if trim:  # the offset is on the plant's input for the whole tick
        n = dp.Gamma.shape[-2]
        Bd[..., :n, 1:2] = dp.Gamma
    C[..., 0, :N], C[..., 1, :N] = Cth[..., 0, :], Cq[..., 0, :]
    if dp.applied is None:
        C[..., 2, :N] = k[..., 0, :]
        if nl:
            C[..., 2, N:] = sf * m.C[0]
        D[..., 2, 0] = dr
    else:
        C[..., 2, :N] = dp.applied
    nb = N - dp.Gamma.shape[-2]
    if not (nl and nb):
        return Ad, Bd, C, D
    # [plant, commands, law] -> [plant, law, commands]: a permutation, exact
    n = N - nb
    perm = np.r_[0:n, N : N + nl, n:N]
    return Ad[..., perm, :][..., perm], Bd[..., perm, :], C[..., perm], D


def lift(Ad: Array, Bd: Array, ticks: int) -> tuple[Array, Array]:
    """The loop over ``ticks`` ticks with its inputs held: (Ad^N, sum_i Ad^i Bd), so that a
    log sample is every N-th tick."""
    if ticks == 1:
        return Ad, Bd
    P, S = Ad, Bd
    for _ in range(ticks - 1):
        S = Ad @ S + Bd
        P = Ad @ P
    return P, S


def close_regime(
    dp: DiscretePlant,
    law: LawMatrices,
    a0: Array,
    u0: float,
    command: float | None,
    fin_per_command: float,
    trim: float,
    watch: list[tuple[Array, Array]],
) -> tuple[Array, Array, Array, Array]:
    """(Ad, Bd, C, D) of one linear regime of a saturating discrete loop (one plant), from
    [theta_r, 1] to [theta, q, fin, asked, watched...] at the ticks.

    ``law`` with ``a0``, ``u0`` is the affine law of the regime (states held by their
    clamps, :meth:`auvid.control.law.Law.clamped`); ``command``: the command held at a clamp
    (None: the law's own); ``trim``: a constant fin offset the plant sees. ``asked`` is the
    law's own command in the regime; each ``watch`` pair (a row over the law's states, a row
    over w) adds an output (the next value a clamped state would take unclamped). State
    order as :func:`close_discrete`'s."""
    N, nl = dp.A.shape[-1], law.states
    n = dp.Gamma.shape[-2]
    sf = fin_per_command
    Cth, Cq = dp.C[0:1], dp.C[1:2]

    def over_plant(row_w: Array) -> Array:  # a row over w, as a row over dp's state
        return float(row_w[THETA]) * Cth[0] + float(row_w[THETA + 1]) * Cq[0]

    asked_x = np.concatenate([over_plant(law.D[0]), law.C[0]])
    asked_r, asked_1 = float(law.D[0, THETA_R]), u0
    if command is None:
        cmd_x, cmd_r, cmd_1 = sf * asked_x, sf * asked_r, sf * asked_1
    else:
        cmd_x, cmd_r, cmd_1 = np.zeros(N + nl), 0.0, sf * command
    nz = N + nl
    Ad, Bd = np.zeros((nz, nz)), np.zeros((nz, 2))
    Ad[:N] = dp.B @ cmd_x[None]
    Ad[:N, :N] += dp.A
    Bd[:N, 0], Bd[:N, 1] = dp.B[:, 0] * cmd_r, dp.B[:, 0] * cmd_1
    Bd[:n, 1] += dp.Gamma[:, 0] * trim
    if nl:
        Ad[N:, :N] = np.outer(law.B[:, THETA], Cth[0]) + np.outer(law.B[:, THETA + 1], Cq[0])
        Ad[N:, N:] = law.A
        Bd[N:, 0], Bd[N:, 1] = law.B[:, THETA_R], a0
    rows = 4 + len(watch)
    C, D = np.zeros((rows, nz)), np.zeros((rows, 2))
    C[0, :N], C[1, :N] = Cth[0], Cq[0]
    if dp.applied is None:
        C[2], D[2] = cmd_x, [cmd_r, cmd_1]
    else:
        C[2, :N] = dp.applied
    C[3], D[3] = asked_x, [asked_r, asked_1]
    for k, (rx, rw) in enumerate(watch):
        C[4 + k] = np.concatenate([over_plant(rw), rx])
        D[4 + k, 0] = float(rw[THETA_R])
    nb = N - n
    if nl and nb:  # [plant, commands, law] -> [plant, law, commands]
        perm = np.r_[0:n, N : N + nl, n:N]
        Ad, Bd, C = Ad[perm][:, perm], Bd[perm], C[:, perm]
    return Ad, Bd, C, D
