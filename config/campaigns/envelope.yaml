# The operating envelope (issue 13): the realistic helix (config/scenarios/helix.yaml: EKF on
# noisy IMU, depth, DVL and USBL, vectored6 thrusters at 200 Hz) under a steady current of
# 0 to 2 m/s from 12 directions, 5 seeds a point, for OSMC, DSMC and PID: 3780 runs of 60 s.
# A run holds its track when its RMSE after the first 5 s is within 5 cm; `rov-campaign report`
# draws, per controller and direction, the largest current held at every speed up to it.
name: envelope
scenario: helix
runner: inprocess
seeds: 5
tolerance: {metric: rmse_after_5s_m, max: 0.05}
grid:
  controller: [OSMC, DSMC, PID]
  current.direction_deg: {from: 0, to: 330, step: 30}
  current.speed_mps: {from: 0.0, to: 2.0, step: 0.1}
