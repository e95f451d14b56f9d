# Bench test on the Pi without ESCs: autopilot.yaml with the thrusters on the virtual bus vcan0
# (deploy/can-up.sh vcan0), the sensor board still on its UART. Watch the commands with
# `rov-can-monitor --interface socketcan --channel vcan0` or `candump vcan0`. Stop the service
# first (it holds the UART): docs/deploy_pi.md, "Bench test".
vehicle: lingrui
frame: vectored6
gains: sitl
controller: OSMC
estimator: ekf
home:
  lat_deg: 36.07
  lon_deg: 120.38
sensor_board:
  device: /dev/ttyAMA0
  baudrate: 921600
output:
  type: can
  interface: socketcan
  channel: vcan0
  bitrate: 1000000            # vcan has no bitrate; kept equal to the vehicle's
  node_id: 10
  esc_map: [0, 1, 2, 3, 4, 5]
  direction: [1, 1, 1, 1, 1, 1]
  scale: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
  status_timeout_s: 0.5
  max_new_errors: 1
  require_status: false       # no ESC answers on vcan0: do not take the thrusters out
gcs:
  bind: 0.0.0.0:14555
  peers: [192.168.2.1:14550]
state_dir: /tmp/osmc-rov-bench   # the vehicle's parameters in /var/lib/osmc-rov stay untouched
log_dir: /tmp/osmc-rov-bench/logs
