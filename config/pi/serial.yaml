# Thrusters on a serial thruster board (docs/serial_protocol.md) on a second UART: on a Pi 4,
# `dtoverlay=uart3` in /boot/firmware/config.txt gives /dev/ttyAMA1 on GPIO 4 (TX) and 5 (RX);
# on a Pi 5, `dtoverlay=uart2-pi5` puts a UART on the same pins (see which /dev/ttyAMA* appears
# and set `device` to it). Used with `output: serial.yaml` in autopilot.yaml.
type: serial
device: /dev/ttyAMA1
baudrate: 460800
status_timeout_s: 0.5         # no STATUS for this long: the board is declared silent
