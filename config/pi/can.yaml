# Thrusters on CAN: six DroneCAN ESCs on the Pi's can0 (an MCP2515 HAT), driven by
# uavcan.equipment.esc.RawCommand; same keys as config/outputs/can.yaml. The bitrate is set by
# deploy/can-up.sh (`ip link`), not here: keep the two equal.
type: can
interface: socketcan
channel: can0
bitrate: 1000000
node_id: 10                   # the autopilot's DroneCAN node id (ESCs need ids of their own)
# Thruster i of config/frames/vectored6.yaml (front_right, front_left, rear_right, rear_left,
# vertical_right, vertical_left) is ESC index esc_map[i]: the esc_index parameter set in each
# ESC with the DroneCAN GUI tool. A thruster that pushes the wrong way gets direction -1.
esc_map: [0, 1, 2, 3, 4, 5]
direction: [1, 1, 1, 1, 1, 1]
scale: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]   # < 1 limits a thruster's command
status_timeout_s: 0.5         # an ESC with no esc.Status for this long is declared silent
max_new_errors: 1             # an ESC whose error_count rises by this much is declared faulted
require_status: true          # false for ESCs that send no esc.Status: they are never taken out
