"""Shared fixtures: vehicle presets and the location of the shared flight logs."""

from pathlib import Path

import pytest

from qball_gcs.config import load_vehicle_config

ROOT = Path(__file__).resolve().parent.parent
SHARED_LOGS = ROOT.parent / "shared" / "data" / "logs"


@pytest.fixture(scope="session")
def qball():
    """Vehicle parameters of the documented Qball-X4 preset."""
    return load_vehicle_config("qball_x4").vehicle


@pytest.fixture(scope="session")
def fig1():
    """Vehicle parameters with K calibrated to the paper's Fig 1(b)."""
    return load_vehicle_config("paper_fig1").vehicle
