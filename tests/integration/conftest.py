"""Fixtures for the loopback tests: a pymavlink ground station that is always closed."""

import pytest

from integration.mavclient import MavClient
from integration.sitl_runner import SitlProcess, running_sitl, sitl_process

__all__ = ["SitlProcess", "running_sitl", "sitl_process"]  # some tests import them from here


@pytest.fixture
def client():
    gcs = MavClient()
    try:
        yield gcs
    finally:
        gcs.close()
