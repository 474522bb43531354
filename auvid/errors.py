"""The exceptions auvid raises for a user's mistake.

Every error a user can cause (a bad file, key or value) is an :class:`AuvidError`. The command
line prints its message on one line and exits with code 2; anything else is a bug in auvid.
Messages name the file, key or value at fault and say how to fix it.
"""

from __future__ import annotations

__all__ = [
    "AuvidError",
    "ConfigError",
    "LogError",
    "ModelError",
    "DesignError",
    "FitError",
]


class AuvidError(Exception):
    """Bad input from the user: the message says what and how to fix it."""


class ConfigError(AuvidError):
    """A configuration or parameter file is missing, unreadable or holds a bad key or value."""


class LogError(AuvidError):
    """A flight log cannot be read or does not hold usable signals."""


class ModelError(AuvidError):
    """A model file or model coefficients are unusable (missing keys, wrong shape, degenerate)."""


class DesignError(AuvidError):
    """A controller design request cannot be met (bad f0, damping or gains)."""


class FitError(AuvidError):
    """Identification cannot proceed on this log (no excitation, too short, no convergence)."""
