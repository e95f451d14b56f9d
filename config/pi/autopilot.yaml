# The vehicle's own configuration: /etc/osmc-rov/autopilot.yaml on the Raspberry Pi (deploy/
# install.sh copies config/pi/ there once; edit the copy). Read by
# `rov-autopilot --vehicle-config FILE` (autopilot/vehicle_config.py); every key is checked at
# start and an unknown key is an error. Relative paths are relative to this file's folder.
# docs/deploy_pi.md walks through each part.
vehicle: lingrui              # config/vehicles/<name>.yaml: mass, added mass, damping
frame: vectored6              # config/frames/<name>.yaml: thruster geometry and limits
gains: sitl                   # config/gains/<name>.yaml: the gain set tuned for real thrusters
controller: OSMC              # SMC, DSMC, OSMC or PID (also the CTRL_TYPE parameter)
estimator: ekf                # the Kalman filter fusing IMU, depth, DVL and position fixes
home:                         # the dive site: the NED origin that GPS fixes are placed around
  lat_deg: 36.07
  lon_deg: 120.38
sensor_board:                 # MAVLink 2 from the sensor board (HIL_SENSOR, HIL_GPS, ODOMETRY)
  device: /dev/ttyAMA0        # the PL011 UART on GPIO 14/15 (docs/deploy_pi.md, "UARTs")
  baudrate: 921600
output: can.yaml              # thrusters: can.yaml (DroneCAN ESCs) or serial.yaml (thruster board)
gcs:                          # the ground station on the tether (BlueOS addressing)
  bind: 0.0.0.0:14555         # all interfaces, so the autopilot starts without the tether;
                              # a GCS may also dial in (mavproxy --master=udpout:192.168.2.2:14555)
  peers: [192.168.2.1:14550]  # the topside computer's QGroundControl
state_dir: /var/lib/osmc-rov  # parameters persist here (the unit's StateDirectory)
log_dir: null                 # or /var/log/osmc-rov (the unit's LogsDirectory): autopilot.npz and
                              # gcs.tlog of each run
