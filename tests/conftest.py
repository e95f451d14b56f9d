"""Shared fixtures: the shipped vehicle and gain set."""
import pytest

from autopilot.control import load_gains
from autopilot.model import load_vehicle


@pytest.fixture(scope="session")
def vehicle():
    return load_vehicle("lingrui")


@pytest.fixture(scope="session")
def gains():
    return load_gains("paper")
