"""A user's config over the config a log gives: key by key.

An autopilot log (ULog, DataFlash) gives its own config: the signals, the law and its
parameters (:mod:`auvid.logs.readers.zeroconfig`). A user's ``--config`` may then be partial:
it replaces only the keys it gives, and the rest still comes from the log.

The rules, table by table:

- top-level keys (``name``, ``logs``) replace the log's;
- ``[signals]``: each signal given (``theta``, ``q``, ``delta``, ``theta_r``, as a string or a
  table) replaces the log's mapping of that signal whole, and so do ``time``; a ``unit``
  other than the log's replaces the whole ``[signals]`` table (the log's scales are for its
  own unit, so its other signals would be read wrong);
- ``[controller]``: a ``preset`` or ``type`` other than the log's replaces the whole table
  (another law: the log's parameters are not its parameters); otherwise key by key, so that
  ``fin_per_command_deg = -20`` alone adds the fin scale to the law the log flew, and
  ``params = "vehicle.param"`` (or a fit report's inline ``parameters``) replaces the log's
  parameter values by the file's;
- ``[conditioning]``, ``[fit]``, ``[design]``: key by key.

For example, with a DataFlash log whose parameters give the ardupilot preset::

    [controller]
    fin_per_command_deg = -20.0
    [conditioning]
    start_s = 120.0

keeps the log's signals and gains, adds the fin scale and starts the fit at 120 s.
"""

from __future__ import annotations

import copy
from typing import Any

__all__ = ["merge_config", "SIGNAL_KEYS"]

SIGNAL_KEYS = ("theta", "q", "delta", "theta_r", "time")


def merge_config(log: dict[str, Any], user: dict[str, Any]) -> dict[str, Any]:
    """``user`` over ``log`` by the rules of the module docstring; neither is changed.
    Values that are not tables where a table is expected are kept as the user gave them,
    for validation to refuse with the key's name."""
    out = copy.deepcopy(log)
    for key, value in user.items():
        base = out.get(key)
        if not isinstance(value, dict) or not isinstance(base, dict):
            out[key] = copy.deepcopy(value)
        elif key == "signals":
            out[key] = _signals(base, value)
        elif key == "controller":
            out[key] = _controller(base, value)
        else:
            out[key] = {**base, **copy.deepcopy(value)}
    return out


def _signals(log: dict[str, Any], user: dict[str, Any]) -> dict[str, Any]:
    if "unit" in user and user["unit"] != log.get("unit", "deg"):
        return copy.deepcopy(user)
    return {**log, **copy.deepcopy(user)}


def _controller(log: dict[str, Any], user: dict[str, Any]) -> dict[str, Any]:
    for key in ("preset", "type"):
        if key in user and user[key] != log.get(key, log.get("preset")):
            return copy.deepcopy(user)
    out = {**log, **copy.deepcopy(user)}
    if "params" in user or "parameters" in user:
        # the law's parameters come from one place: the user's (a params file or table, or
        # a fit report's inline parameters), no longer the log's
        for key in ("params", "parameters", "params_from"):
            if key not in user:
                out.pop(key, None)
    return out
