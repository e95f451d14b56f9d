# Thrusters on CAN: six DroneCAN ESCs (uavcan.equipment.esc.RawCommand / esc.Status), as the
# SITL runs them (`rov-sitl --thrusters can`). The SITL has no SocketCAN (no vcan module in its
# kernel), so the bus is a socketcand server on 127.0.0.1 that the SITL hosts (sitl/can_hub.py);
# on the vehicle use config/pi/can.yaml (interface socketcan, channel can0).
type: can
interface: socketcand
channel: can0                 # the bus name the socketcand server serves
host: 127.0.0.1               # socketcand only
port: 29536                   # socketcand only (the launcher passes the SITL's free port)
bitrate: 1000000              # DroneCAN's usual 1 Mbit/s (socketcan: set by `ip link`, see deploy/can-up.sh)
node_id: 10                   # the autopilot's DroneCAN node id
# Thruster i of the frame file (config/frames/vectored6.yaml) is ESC index esc_map[i]; an ESC
# wired reversed gets direction -1; scale < 1 limits a thruster's command.
esc_map: [0, 1, 2, 3, 4, 5]
direction: [1, 1, 1, 1, 1, 1]
scale: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
status_timeout_s: 0.5         # an ESC with no esc.Status for this long is declared silent
max_new_errors: 1             # an ESC whose error_count rises by this much is declared faulted
require_status: true          # false for ESCs that send no esc.Status: they are never taken out
