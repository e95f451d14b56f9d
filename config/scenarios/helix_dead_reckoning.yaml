# helix without the acoustic fix: GPS only while the antenna is within 0.3 m of the surface,
# then dead reckoning on DVL (bottom and water track), IMU and depth. Otherwise as helix.yaml.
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
  speed_mps: 1.0
  direction_deg: 0.0
  gauss_markov: {mu: 1.0, psd: 1.0e-5}
disturbance:
  amplitude: [10.0, 10.0, 10.0, 10.0]
  omega_radps: 0.2
frame: vectored6
sensors: realistic
home: {lat_deg: 36.07, lon_deg: 120.38}     # Qingdao, where Lingrui-class ROVs inspect cables
