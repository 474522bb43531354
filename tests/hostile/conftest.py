"""The fixtures of the hostile-input cases: a folder of copied samples, a fit report."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from . import hostile_files as hf
from .support import Env


@pytest.fixture
def env(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Env:
    monkeypatch.chdir(tmp_path)
    csv = hf.write(tmp_path / "log.csv", hf.csv_rows())
    cfg = hf.config(tmp_path / "log.toml")
    mcap = tmp_path / "nominal.mcap"
    shutil.copy(hf.S / "vt475-nominal.mcap", mcap)
    jmcap = tmp_path / "nominal.json.mcap"
    shutil.copy(hf.S / "vt475-nominal.json.mcap", jmcap)
    model = tmp_path / "model.json"
    shutil.copy(hf.MODEL, model)
    vehicle = tmp_path / "vehicle.toml"
    shutil.copy(hf.VEHICLE, vehicle)
    return Env(tmp_path, csv, cfg, mcap, jmcap, model, vehicle)


@pytest.fixture(scope="module")
def nominal_fit(sample_fit) -> bytes:
    """The fit report of the nominal sample (fitted once per run), for the tests that only
    need some report to design from (its log stays where the report says)."""
    return sample_fit("vt475-nominal.mcap").report.read_bytes()
