"""Shared fixtures: the shipped vehicle and gain set, a pair of python-can buses, and the
processes a test starts."""
import uuid

import can
import pytest

from sitl_helpers import Procs

from autopilot.control import load_gains
from autopilot.model import load_vehicle


@pytest.fixture(scope="session")
def vehicle():
    return load_vehicle("lingrui")


@pytest.fixture(scope="session")
def gains():
    return load_gains("paper")


@pytest.fixture
def buses():
    """Two python-can Bus objects on one fresh ``virtual`` channel (they see each other's
    frames): (autopilot side, ESC / monitored side)."""
    channel = f"test-{uuid.uuid4().hex}"
    a = can.Bus(interface="virtual", channel=channel)
    b = can.Bus(interface="virtual", channel=channel)
    yield a, b
    a.shutdown()
    b.shutdown()


@pytest.fixture
def procs(tmp_path):
    """Processes started by the test; none is left when it ends, pass or fail."""
    p = Procs(tmp_path)
    try:
        yield p
    finally:
        p.cleanup()
