"""Vehicle files: the physical parameters of equation (2) under ``[vehicle]``."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

from auvid.bounds import check
from auvid.config.validate import check_keys, number, read_toml, string
from auvid.errors import AuvidError, ConfigError
from auvid.models import VehicleParameters

__all__ = ["load_vehicle", "PARAMETER_BOUNDS"]

# Which bound of :mod:`auvid.bounds` each parameter of equation (2) keeps to.
PARAMETER_BOUNDS = {
    "m_kg": "mass_kg",
    "mx_kg": "mass_kg",
    "mz_kg": "mass_kg",
    "Jy_kgm2": "Jy_kgm2",
    "rho_kgm3": "rho_kgm3",
    "V0_ms": "V0_ms",
    "Ab_m2": "area_m2",
    "Af_m2": "area_m2",
    "L_m": "length_m",
    "xf_m": "position_m",
    "xcg_m": "position_m",
    "zcg_m": "position_m",
    "CD0": "hydro_coefficient",
    "CLa": "hydro_coefficient",
    "CLd": "hydro_coefficient",
    "Cma": "hydro_coefficient",
    "Cmq": "hydro_coefficient",
    "Fw_N": "weight_N",
}


def load_vehicle(path: str | Path) -> tuple[str, VehicleParameters]:
    """Read ``[vehicle]`` of a vehicle file; returns (name, parameters)."""
    data = read_toml(path)
    check_keys(str(path), data, ("name", "vehicle"))
    if "vehicle" not in data or not isinstance(data["vehicle"], dict):
        raise ConfigError(f"{path}: missing the [vehicle] table of physical parameters")
    t = data["vehicle"]
    names = [f.name for f in fields(VehicleParameters)]
    where = f"{path} [vehicle]"
    check_keys(where, t, names)
    missing = [n for n in names if n not in t]
    if missing:
        raise ConfigError(f"{where}: missing {', '.join(missing)}")
    values = {
        k: check(PARAMETER_BOUNDS[k], number(where, k, t[k]), param=k, where=where) for k in names
    }
    try:
        vp = VehicleParameters(**values)
    except ConfigError:
        raise
    except AuvidError as e:  # ModelError from the parameters' own checks
        raise ConfigError(f"{where}: {e}") from None
    return string(str(path), "name", data.get("name", Path(path).stem)), vp
