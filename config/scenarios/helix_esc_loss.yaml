# The helix of helix.yaml with a thruster lost on the way: at 20 s the front-right ESC dies
# (no thrust, no status). Flown with `--thrusters can` or `serial` the autopilot sees its
# status stop, says so (STATUSTEXT, SYS_STATUS, ESC_INFO) and allocates over the five
# thrusters left; with `hil` it cannot tell and keeps commanding the dead one. The current is
# 0.3 m/s: with one diagonal thruster gone, the other on that diagonal alone pushes along it
# (51 N, against 102 N with both), too little against helix.yaml's 1 m/s at some headings.
vehicle: lingrui
gains: sitl
controller: OSMC
control_rate_hz: 200
dt_s: 0.001
duration_s: 60.0
seed: 11
reference: helix
initial:
  eta: [0.2, 0.8, 0.0, 0.0]
  nu_r: [0.0, 0.0, 0.0, 0.0]
current:
  speed_mps: 0.3
  direction_deg: 0.0
  gauss_markov: {mu: 1.0, psd: 1.0e-5}
disturbance:
  amplitude: [10.0, 10.0, 10.0, 10.0]
  omega_radps: 0.2
frame: vectored6
sensors: realistic
sensor_overrides:
  usbl: {enabled: true, rate_hz: 5.0, sigma_m: 0.05}
home: {lat_deg: 36.07, lon_deg: 120.38}     # Qingdao, where Lingrui-class ROVs inspect cables
thruster_faults:
  - {thruster: 0, at_s: 20.0, kind: silent}
