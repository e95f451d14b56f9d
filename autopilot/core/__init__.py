"""The vehicle core: modes, failsafes, the mission held, guidance selection, parameters (no I/O)."""
