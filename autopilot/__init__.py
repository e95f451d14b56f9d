"""The autopilot. Its per-tick modules may be compiled (config/compiled.py): which form
runs is picked here, before any of them is imported."""
from config import compiled

compiled.install()
