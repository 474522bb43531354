"""The exceptions auvid raises for a user's mistake.

Every error a user can cause (a bad file, key or value) is an :class:`AuvidError`. The command
line prints its message on one line and exits with code 2; anything else is a bug in auvid.
Messages name the file, key or value at fault and say how to fix it.

A bad value of a named setting (``f0_hz``, ``validate``) carries ``param``, ``value`` and
``reason``: the library names the parameter as the Python API and the config files spell it,
and the command line, which knows its own flags, rewrites the name as the flag
(``f0_hz = -1`` becomes ``--f0 -1``).
"""

from __future__ import annotations

from typing import Any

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

    def __init__(self, message: str = "", *, param: str | None = None, value: Any = None) -> None:
        super().__init__(message)
        self.param = param
        self.value = value
        self.reason = message

    @classmethod
    def bad_value(cls, param: str, value: Any, reason: str, where: str = "") -> AuvidError:
        """``[where: ]param = value: reason``, with the parts kept for the command line."""
        prefix = f"{where}: " if where else ""
        err = cls(f"{prefix}{param} = {_show(value)}: {reason}", param=param, value=value)
        err.reason = reason
        return err

    def with_flag(self, flag: str) -> str:
        """The message with the parameter written as a command-line flag."""
        if self.param is None:
            return str(self)
        return f"{flag} {_show(self.value)}: {self.reason}"


def _show(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, str):
        return repr(value)
    return str(value)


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
