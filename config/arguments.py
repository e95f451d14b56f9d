"""Command-line value types shared by the processes (argparse ``type=``): a bad value is an
argparse error (exit 2, one line naming the option), never a traceback or a run of 0 ticks."""
from __future__ import annotations

import argparse
import math


def port(text: str) -> int:
    """A TCP / UDP port, 0 (any free one) to 65535."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"port {value} is not in 0..65535")
    return value


def address(text: str) -> tuple[str, int]:
    """HOST:PORT (HOST defaults to 127.0.0.1)."""
    host, sep, number = text.rpartition(":")
    if not sep:
        raise argparse.ArgumentTypeError(f"{text!r} is not HOST:PORT")
    return host or "127.0.0.1", port(number)


def positive(text: str) -> float:
    """A finite number > 0 (durations, rates)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number > 0")
    return value


def peer(text: str) -> str:
    """HOST:PORT checked, passed on as written (the launcher hands it to the autopilot)."""
    address(text)
    return text
