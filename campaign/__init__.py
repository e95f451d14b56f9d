"""Runs of the simulated world and the autopilot in one process (issue 13: campaigns)."""
