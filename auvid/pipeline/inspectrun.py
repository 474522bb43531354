"""``auvid inspect`` as a call: a log in, what is in it and whether a fit can run, out; and
the config it was read with, as a file to edit.

:func:`inspect_log` reads the log for inspection (every source listed, signals that cannot
be read recorded rather than refused), conditions it when its four signals are there, and
renders the inspect report (:mod:`auvid.report.inspectreport`): in full, or what could be
read. :meth:`Inspection.config_toml` is the config it was read with (the log's own, or a
user's config merged over it) as TOML, each key commented with where it came from.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from auvid.config import LogConfig
from auvid.config.logconfig import ConfigTable
from auvid.errors import AuvidError, LogError

__all__ = ["Inspection", "inspect_log"]


@dataclass(frozen=True)
class Inspection:
    """What ``auvid inspect`` found: the ``report`` (schema ``auvid.inspect/1``), the config
    the log was read with as the tables of its file (``table``; None when it has none),
    where each of its keys came from (``choices``) and what the log gives no config for
    (``unchosen``, e.g. the law of an autopilot auvid has no preset for)."""

    path: str
    report: dict[str, Any]
    table: dict[str, Any] | None
    choices: dict[str, str] = field(default_factory=dict)
    unchosen: str | None = None

    @property
    def ready(self) -> bool:
        """Whether ``auvid fit`` accepts the log."""
        return bool(self.report["ready_to_fit"])

    @property
    def why_not_ready(self) -> str | None:
        """The one line a fit would refuse the log with (None when it is ready)."""
        why = self.report.get("why_not_ready")
        return None if why is None else str(why)

    def config_toml(self) -> str:
        """The config as TOML to edit and pass back as ``--config``: the signals and law as
        chosen, each key commented with where it came from."""
        from auvid.config.tomlout import config_toml

        if self.table is None:
            raise AuvidError(
                f"{self.path}: the log gives no config of its own and none was given, so "
                "there is none to write; write one from the listing (configs/README.md)"
            )
        table = self.table
        name = Path(self.path).name
        header = [
            f"auvid log config for {name}, as auvid inspect chose it (--write-config).",
            "Edit it and pass it as --config. Over an autopilot's log a config may be partial:",
            "its keys replace the log's own key by key, the rest still comes from the log.",
        ]
        who = self.choices.get("autopilot")
        if who:
            header.append(f"Written by {who}; each comment says where a value came from.")
        if self.unchosen:
            header += ["", f"[controller]: {self.unchosen}"]
        return config_toml(table, self.choices, header)


def inspect_log(
    path: str | Path,
    config: str | Path | LogConfig | ConfigTable | None = None,
    salvage: bool = False,
) -> Inspection:
    """Inspect the log at ``path`` (with ``config``, a file, a LogConfig or a ConfigTable,
    merged over an autopilot's own config; None: the config the log gives)."""
    from auvid.config.logconfig import load_config_table
    from auvid.logs import read_raw
    from auvid.logs.condition import condition
    from auvid.report.inspectreport import inspect_report, partial_inspect_report

    p = Path(path)
    given = load_config_table(config) if isinstance(config, str | Path) else config
    raw, cfg, used = read_raw(p, given, salvage, partial=True)
    if cfg is not None and not raw.missing:
        try:
            report = inspect_report(condition(raw, cfg, used), cfg, raw)
        except LogError as e:  # the signals are there but unusable: say so, with the rest
            report = partial_inspect_report(raw, cfg, used, problem=str(e))
    else:
        report = partial_inspect_report(raw, cfg, used)
    if cfg is not None and cfg.given is not None:
        table: dict[str, Any] | None = cfg.given.data
    elif cfg is not None:
        table = cfg.to_dict()
    else:
        table = raw.embedded_config
    unchosen = None
    if cfg is None and raw.missing:
        unchosen = next(iter(raw.missing.values()))
    return Inspection(str(p), report, table, dict(raw.config_choices), unchosen)
