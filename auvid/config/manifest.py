"""Batch manifests: the payload configurations to fit and design, their design settings and
the gates a team accepts (TOML; paths relative to the manifest). Log configs that list their
own ``logs`` make a manifest too.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from auvid.config.logconfig import DesignSettings, load_log_config, parse_design_settings
from auvid.config.validate import boolean, check_keys, optional_number, read_toml, table
from auvid.errors import ConfigError

__all__ = [
    "FLOWN",
    "Gates",
    "Job",
    "Manifest",
    "load_manifest",
    "manifest_from_configs",
    "with_overrides",
]

FLOWN = ("robust", "nominal")


@dataclass(frozen=True)
class Gates:
    """What a configuration must reach. ``flown``: the gains the team prefers to fly
    ("robust" or "nominal"); the recommendation of ``auvid design`` takes them when they pass
    its checks, another set when they do not (:func:`auvid.batch.gates.flown_gains`).
    ``require_recommended``: fail when auvid recommends not flying at all."""

    min_phase_margin_deg: float | None = None
    max_delta: float | None = None
    require_robust_feasible: bool = False
    flown: str = "robust"
    require_recommended: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class Job:
    """One configuration to fit and design: its logs (fitted jointly), its log config (None:
    embedded in the MCAP logs), design settings (None: the config's own) and gates."""

    name: str
    logs: tuple[str, ...]
    config: str | None
    design: DesignSettings | None
    gates: Gates


@dataclass(frozen=True)
class Manifest:
    jobs: tuple[Job, ...]
    source: str
    gates: Gates = field(default_factory=Gates)


def parse_gates(where: str, t: dict[str, Any]) -> Gates:
    check_keys(where, t, [f.name for f in fields(Gates)])
    flown = t.get("flown", "robust")
    if flown not in FLOWN:
        raise ConfigError(f'{where}: flown = {flown!r}; use "robust" or "nominal"')
    return Gates(
        min_phase_margin_deg=optional_number(
            where, "min_phase_margin_deg", t.get("min_phase_margin_deg")
        ),
        max_delta=optional_number(where, "max_delta", t.get("max_delta")),
        require_robust_feasible=boolean(
            where, "require_robust_feasible", t.get("require_robust_feasible", False)
        ),
        flown=flown,
        require_recommended=boolean(
            where, "require_recommended", t.get("require_recommended", False)
        ),
    )


def load_manifest(path: str | Path) -> Manifest:
    """Read a batch manifest; log and config paths are relative to the manifest's folder."""
    p = Path(path)
    data = read_toml(p)
    w = str(p)
    check_keys(w, data, ("design", "gates", "configuration"))
    design = (
        parse_design_settings(f"{w} [design]", table(w, data, "design"))
        if "design" in data
        else None
    )
    gates = parse_gates(f"{w} [gates]", table(w, data, "gates"))
    entries = data.get("configuration", [])
    if not isinstance(entries, list) or not entries:
        raise ConfigError(f"{w}: no [[configuration]] entries; add one per payload configuration")
    jobs = []
    seen: set[str] = set()
    for i, e in enumerate(entries):
        we = f"{w} [[configuration]] #{i + 1}"
        if not isinstance(e, dict):
            raise ConfigError(f"{we}: must be a table")
        check_keys(we, e, ("name", "logs", "config"))
        name = e.get("name")
        if not isinstance(name, str) or not name:
            raise ConfigError(f"{we}: needs a name")
        if name in seen:
            raise ConfigError(f"{we}: name {name!r} is used twice; names must be unique")
        seen.add(name)
        logs = e.get("logs", [])
        logs = [logs] if isinstance(logs, str) else logs
        if not isinstance(logs, list) or not logs or not all(isinstance(x, str) for x in logs):
            raise ConfigError(f"{we} ({name}): logs must be a list of one or more log files")
        cfg = e.get("config")
        if cfg is not None and not isinstance(cfg, str):
            raise ConfigError(f"{we} ({name}): config must be a file path")
        jobs.append(
            Job(
                name=name,
                logs=tuple(str(p.parent / x) for x in logs),
                config=str(p.parent / cfg) if cfg else None,
                design=design,
                gates=gates,
            )
        )
    return Manifest(tuple(jobs), w, gates)


def manifest_from_configs(paths: list[Path]) -> Manifest:
    """A manifest from log configs that list their own ``logs``."""
    jobs = []
    for p in paths:
        cfg = load_log_config(p)
        if not cfg.logs:
            raise ConfigError(f'{p}: lists no logs; add logs = ["..."] or use a manifest')
        jobs.append(Job(cfg.name, cfg.logs, str(p), None, Gates()))
    return Manifest(tuple(jobs), ", ".join(str(p) for p in paths))


def with_overrides(m: Manifest, design: dict[str, Any], gates: dict[str, Any]) -> Manifest:
    """Command-line design settings and gates win over the manifest's."""
    jobs = []
    for j in m.jobs:
        d = j.design
        if design:
            d = replace(d or DesignSettings(), **design)
        jobs.append(replace(j, design=d, gates=replace(j.gates, **gates)))
    return replace(m, jobs=tuple(jobs), gates=replace(m.gates, **gates))
