"""State estimation (DESIGN 4.2): the EKF (``Estimator``) and the ideal-sensor ``PassThrough``.

Both take ``ImuSample`` / ``DepthSample`` / ``PositionFix`` / ``DvlVelocity`` and give an
``Estimate``; they are pure and clock-free (time only from the samples).
"""
from __future__ import annotations

from autopilot.estimation.config import EstimatorConfig, load_estimator_config
from autopilot.estimation.ekf import N_STATES, STATE_NAMES, Estimator
from autopilot.estimation.passthrough import PassThrough

ESTIMATORS = ("ekf", "passthrough")


def make_estimator(kind: str, config_name: str = "default") -> Estimator | PassThrough:
    """``"ekf"``: the Kalman filter with ``config/estimator/<config_name>.yaml``;
    ``"passthrough"``: exact measurements taken as they are (``sensors: ideal``)."""
    key = kind.lower()
    if key == "ekf":
        return Estimator.from_config(config_name)
    if key == "passthrough":
        return PassThrough.from_config(config_name)
    raise ValueError(f"unknown estimator '{kind}' (choose from {', '.join(ESTIMATORS)})")


__all__ = ["ESTIMATORS", "Estimator", "EstimatorConfig", "N_STATES", "PassThrough",
           "STATE_NAMES", "load_estimator_config", "make_estimator"]
