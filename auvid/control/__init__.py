"""The laws that fly, written once: one interface (:class:`Law`) for every linear pitch law,
continuous or discrete at its own loop rate, and the loops they close around a plant.

- :mod:`~auvid.control.law`: the interface (state space on w = [theta_r, theta, q], timing,
  fin per command, fin limit);
- :mod:`~auvid.control.pid`: the paper's PID, continuous or digital;
- :mod:`~auvid.control.statespace`: any discrete linear law;
- :mod:`~auvid.control.loop`: the closed loop, continuous or sampled with its delay.

To add a law: one module with a frozen dataclass implementing :class:`Law` (its equations in
:meth:`Law.matrices`), and its ``type`` in :mod:`auvid.config.logconfig`'s parser.
"""

from auvid.control.law import MAX_DELAY_SAMPLES, Law, LawMatrices, check_delay, law_response
from auvid.control.loop import Actuator
from auvid.control.pid import PID, Controller
from auvid.control.statespace import StateSpaceLaw

__all__ = [
    "MAX_DELAY_SAMPLES",
    "Law",
    "LawMatrices",
    "PID",
    "Controller",
    "StateSpaceLaw",
    "Actuator",
    "check_delay",
    "law_response",
]
