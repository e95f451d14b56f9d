# Sensor noise (issue 13): the realistic helix with every noise figure of its sensor suite
# (config/sensors/realistic.yaml and the scenario's USBL: IMU noise densities and bias walks,
# compass, depth, DVL and USBL sigmas) scaled from x0.5 to x4, OSMC against the PID baseline,
# 5 seeds a point: 60 runs of 60 s.
name: noise
scenario: helix
runner: inprocess
seeds: 5
tolerance: {metric: rmse_after_5s_m, max: 0.05}
grid:
  controller: [OSMC, PID]
  sensor_noise_scale: [0.5, 1.0, 1.5, 2.0, 3.0, 4.0]
