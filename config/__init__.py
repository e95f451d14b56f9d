"""The YAML configuration shipped with osmc-rov (vehicles, gains, scenarios, ...)."""
from pathlib import Path

CONFIG_DIR = Path(__file__).resolve().parent
