"""Fixtures for the loopback tests: a pymavlink ground station that is always closed."""

import pytest

from tests.integration.mavclient import MavClient


@pytest.fixture
def client():
    gcs = MavClient()
    try:
        yield gcs
    finally:
        gcs.close()
