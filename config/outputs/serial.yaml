# Thrusters on a serial thruster board (the paper's MK66), framed protocol of
# docs/serial_protocol.md, as the SITL runs it (`rov-sitl --thrusters serial`: the board is
# simulated on a pty whose path the launcher passes). On the vehicle: config/pi/serial.yaml.
type: serial
device: /dev/ttyAMA1
baudrate: 460800
status_timeout_s: 0.5         # no STATUS for this long: the board is declared silent
