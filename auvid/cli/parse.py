"""Flag values that need more than typer's parsing, read into the library's types; a bad one
is refused naming the setting (the command line shows it as the flag)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from auvid.errors import DesignError

if TYPE_CHECKING:
    from auvid.config.logconfig import ConfigTable

__all__ = ["log_config", "f0_hz"]


def log_config(config: Path | None) -> ConfigTable | None:
    """``--config FILE`` read as TOML, not yet validated: over an autopilot's log it may be
    partial, and is merged over the log's own config key by key before it is checked
    (:mod:`auvid.config.merge`); over other logs it is checked whole. None without one (an
    MCAP may embed its own config, an autopilot's log gives its own)."""
    from auvid.config.logconfig import load_config_table

    return load_config_table(config) if config is not None else None


def f0_hz(text: str | None) -> float | str | None:
    """``--f0-hz HZ|auto``: a frequency in Hz, "auto", or None when not given."""
    if text is None or text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise DesignError.bad_value("f0_hz", text, 'give the frequency in Hz, or "auto"') from None
