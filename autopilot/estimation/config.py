"""Estimator settings (``config/estimator/<name>.yaml``) loaded into a typed, validated object."""
from __future__ import annotations

from dataclasses import dataclass

from config.loader import Section, open_config


@dataclass(frozen=True)
class EstimatorConfig:
    name: str
    gravity_mps2: float
    # process noise (continuous densities)
    gyro_noise_density: float          # rad/s/sqrt(Hz)
    accel_noise_density: float         # m/s^2/sqrt(Hz)
    gyro_bias_random_walk: float       # rad/s/sqrt(s)
    accel_bias_random_walk: float      # m/s^2/sqrt(s)
    position_noise_density: float      # m/sqrt(s)
    current_noise_density: float       # m/s/sqrt(s)
    current_time_constant_s: float     # s; 0: random walk
    # initial 1-sigma
    sigma0_position_m: float
    sigma0_depth_m: float
    sigma0_heading_rad: float
    sigma0_velocity_mps: float
    sigma0_yaw_rate_radps: float
    sigma0_current_mps: float
    sigma0_gyro_bias_radps: float
    sigma0_accel_bias_mps2: float
    # measurements
    depth_sigma_m: float
    mag_noise_gauss: float
    heading_sigma_min_rad: float
    mag_declination_rad: float
    min_position_sigma_m: float
    min_dvl_sigma_mps: float
    # gate and validity
    position_chi2: float
    position_reinit_after: int
    velocity_gate_sigma: float
    heading_gate_sigma: float
    position_valid_sigma_m: float
    max_step_s: float
    max_substeps: int


def load_estimator_config(name_or_path: str = "default") -> EstimatorConfig:
    """Load ``config/estimator/<name>.yaml`` (or a YAML path); every key is checked and an
    error names the file and the key."""
    cfg = open_config("estimator", name_or_path)
    proc = cfg.section("process")
    init = cfg.section("initial_sigma")
    meas = cfg.section("measurement")
    gate = cfg.section("gate")

    def pos(sec: Section, key: str) -> float:
        return sec.number(key, positive=True)

    def nonneg(sec: Section, key: str) -> float:
        return sec.number(key, minimum=0.0)

    return EstimatorConfig(
        name=str(name_or_path),
        gravity_mps2=pos(cfg, "gravity_mps2"),
        gyro_noise_density=pos(proc, "gyro_noise_density"),
        accel_noise_density=pos(proc, "accel_noise_density"),
        gyro_bias_random_walk=nonneg(proc, "gyro_bias_random_walk"),
        accel_bias_random_walk=nonneg(proc, "accel_bias_random_walk"),
        position_noise_density=nonneg(proc, "position_noise_density"),
        current_noise_density=nonneg(proc, "current_noise_density"),
        current_time_constant_s=nonneg(proc, "current_time_constant_s"),
        sigma0_position_m=pos(init, "position_m"),
        sigma0_depth_m=pos(init, "depth_m"),
        sigma0_heading_rad=pos(init, "heading_rad"),
        sigma0_velocity_mps=pos(init, "velocity_mps"),
        sigma0_yaw_rate_radps=pos(init, "yaw_rate_radps"),
        sigma0_current_mps=pos(init, "current_mps"),
        sigma0_gyro_bias_radps=pos(init, "gyro_bias_radps"),
        sigma0_accel_bias_mps2=pos(init, "accel_bias_mps2"),
        depth_sigma_m=pos(meas, "depth_sigma_m"),
        mag_noise_gauss=pos(meas, "mag_noise_gauss"),
        heading_sigma_min_rad=pos(meas, "heading_sigma_min_rad"),
        mag_declination_rad=meas.number("mag_declination_rad", minimum=-3.1416, maximum=3.1416),
        min_position_sigma_m=pos(meas, "min_position_sigma_m"),
        min_dvl_sigma_mps=pos(meas, "min_dvl_sigma_mps"),
        position_chi2=pos(gate, "position_chi2"),
        position_reinit_after=gate.integer("position_reinit_after", minimum=0),
        velocity_gate_sigma=gate.number("velocity_sigma", 5.0, minimum=1.0),
        heading_gate_sigma=gate.number("heading_sigma", 5.0, minimum=1.0),
        position_valid_sigma_m=pos(cfg, "position_valid_sigma_m"),
        max_step_s=pos(cfg, "max_step_s"),
        max_substeps=cfg.integer("max_substeps", minimum=1),
    )
