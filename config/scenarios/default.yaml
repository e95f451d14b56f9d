# What `rov-sitl` runs with no arguments: the vehicle disarmed at the surface at home, a
# moderate current (the paper's "conventional" 1 m/s, within the thrusters' reach), realistic sensors (with the acoustic fix, so AUTO and GUIDED work at
# depth), paced to wall time, waiting for ground stations for as long as it runs. Arm it, pick
# a mode and upload a mission from QGroundControl, MAVProxy, MAVSDK or rov-mission.
vehicle: lingrui
gains: sitl
controller: OSMC
control_rate_hz: 200
dt_s: 0.001
duration_s: 86400.0
speedup: 1
surface: true                 # floats at the surface when disarmed (2 cm freeboard)
seed: 1
reference: none
start_armed: false
initial:
  eta: [0.0, 0.0, 0.0, 0.0]
  nu_r: [0.0, 0.0, 0.0, 0.0]
current:
  speed_mps: 1.0
  direction_deg: 45.0
  gauss_markov: {mu: 1.0, psd: 1.0e-5}
disturbance:
  amplitude: [2.0, 2.0, 2.0, 0.5]
  omega_radps: 0.2
frame: vectored6
sensors: realistic
sensor_overrides:
  usbl: {enabled: true, rate_hz: 5.0, sigma_m: 0.05}
home: {lat_deg: 36.07, lon_deg: 120.38}
