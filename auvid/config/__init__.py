"""Configuration files -> frozen dataclasses, every key validated.

* log configs (:class:`LogConfig`): where each signal is, the controller, the settings;
* vehicle files (:func:`load_vehicle`): physical parameters under ``[vehicle]``;
* batch manifests (:class:`Manifest`): configurations, design settings and gates.

An unknown or misspelt key is an error that names it and the nearest valid key.
"""

from auvid.config.logconfig import (
    SIGNALS,
    ConditioningConfig,
    LogConfig,
    SignalsConfig,
    SignalSpec,
    load_log_config,
    parse_log_config,
)
from auvid.config.manifest import Gates, Job, Manifest, load_manifest, manifest_from_configs
from auvid.config.settings import DesignSettings, FitSettings
from auvid.config.validate import read_toml
from auvid.config.vehicle import load_vehicle

__all__ = [
    "SIGNALS",
    "SignalSpec",
    "SignalsConfig",
    "ConditioningConfig",
    "FitSettings",
    "DesignSettings",
    "LogConfig",
    "parse_log_config",
    "load_log_config",
    "load_vehicle",
    "read_toml",
    "Gates",
    "Job",
    "Manifest",
    "load_manifest",
    "manifest_from_configs",
]
