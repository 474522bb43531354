"""The autopilot laws by preset name, each built from the autopilot's own parameters.

To add a preset: a law module with a ``*_from_params`` builder, and one line here.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from auvid.control.ardupilot import ardupilot_from_params
from auvid.control.law import Law
from auvid.control.px4 import px4_mc_from_params, px4_uuv_from_params

__all__ = ["PRESETS", "preset_law"]

#: preset name -> builder(values, need, **timing) -> Law
PRESETS: dict[str, Callable[..., Law]] = {
    "ardupilot": ardupilot_from_params,
    "px4-mc": px4_mc_from_params,
    "px4-uuv": px4_uuv_from_params,
}


def preset_law(name: str, values: dict[str, float], need: Any, **timing: Any) -> Law:
    """The law of preset ``name`` with the parameters ``values``; ``need(name, why)``
    refuses a missing one (naming the parameter and the file)."""
    return PRESETS[name](values, need, **timing)
