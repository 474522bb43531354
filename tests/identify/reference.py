"""Independent references for the tests: the closed loop simulated by scipy.signal.lsim."""

from __future__ import annotations

import math

import numpy as np

from auvid.control import Controller
from auvid.identify import ModelFit
from auvid.identify.cost import DEG
from auvid.logs.flightlog import FlightLog
from auvid.sampling import closed_loop, trim_input


def lsim_residual_rms(mf: ModelFit, log: FlightLog, ctl: Controller, start: int = 0):
    """RMS errors (deg, deg/s, deg) of a reported model against the log from sample
    ``start`` on, simulated by lsim from the reported initial state with the reported trim
    (zero-order hold on theta_r: exact for a held input)."""
    from scipy.signal import lsim

    ss = mf.model.state_space()
    sys_ = closed_loop(ss, ctl)
    B = np.hstack([sys_.B, trim_input(ss, ctl)])
    D = np.hstack([sys_.D, np.zeros((3, 1))])
    trim = math.radians(mf.trim_deg[0]) if mf.trim_deg else 0.0
    u = np.column_stack([log.theta_r, np.full(log.n, trim)])
    _, y, _ = lsim((sys_.A, B, sys_.C, D), u, log.t, X0=mf.initial_states[0], interp=False)
    r = (y.T - np.array([log.theta, log.q, log.delta]))[:, start:]
    return np.sqrt(np.mean(r**2, axis=1)) * DEG
