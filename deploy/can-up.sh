#!/usr/bin/env bash
# Bring up a CAN interface for osmc-rov (run as root; osmc-rov-can.service runs it at boot).
#
#   can-up.sh can0 [BITRATE]   a real bus (MCP2515 HAT): down, then up at BITRATE bit/s
#                              (default 1000000) with automatic bus-off recovery after 100 ms
#   can-up.sh vcan0            a virtual bus for bench tests: loads vcan, creates it, up
#
# Any interface named vcan* is virtual. Exit codes: 0 up, 2 usage, 3 no such interface or no
# vcan module, 4 not root, otherwise that of the failing `ip` command.
set -euo pipefail

readonly DEFAULT_BITRATE=1000000
# DroneCAN commands go out at the control rate: a short queue drops stale commands instead of
# sending a backlog after a bus-off, yet absorbs one tick's burst (the default is 10 frames)
readonly TXQUEUELEN=100
readonly RESTART_MS=100

usage() {
    [[ $# -eq 0 ]] || echo "can-up.sh: $1" >&2
    cat >&2 <<'USAGE'
usage: can-up.sh IFACE [BITRATE]
  can-up.sh can0 [1000000]   real CAN: bitrate in bit/s (10000..1000000), restart-ms 100
  can-up.sh vcan0            virtual CAN (any name starting with vcan; a bitrate is ignored)
USAGE
    exit 2
}

fail() {
    echo "can-up.sh: $2" >&2
    exit "$1"
}

real_can() {
    local iface=$1 bitrate=$2
    ip link show dev "$iface" >/dev/null 2>&1 ||
        fail 3 "no interface $iface: is the mcp2515 overlay loaded? (dmesg | grep -i mcp251)"
    ip link set dev "$iface" down
    ip link set dev "$iface" txqueuelen "$TXQUEUELEN"
    ip link set dev "$iface" up type can bitrate "$bitrate" restart-ms "$RESTART_MS"
    echo "can-up.sh: $iface up at $bitrate bit/s"
}

virtual_can() {
    local iface=$1
    modprobe vcan 2>/dev/null || fail 3 "no vcan module in this kernel"
    if ! ip link show dev "$iface" >/dev/null 2>&1; then
        ip link add dev "$iface" type vcan
    fi
    ip link set dev "$iface" txqueuelen "$TXQUEUELEN"
    ip link set dev "$iface" up
    echo "can-up.sh: $iface (virtual) up"
}

main() {
    [[ $# -ge 1 && $# -le 2 ]] || usage
    local iface=$1 bitrate=${2:-$DEFAULT_BITRATE}
    [[ $iface =~ ^[A-Za-z0-9_.-]{1,15}$ ]] || usage "bad interface name '$iface'"
    # no leading zero: bash arithmetic would read it as octal
    if ! [[ $bitrate =~ ^[1-9][0-9]{4,6}$ ]] || ((bitrate > 1000000)); then
        usage "bad bitrate '$bitrate'"
    fi
    [[ $EUID -eq 0 ]] || fail 4 "must run as root (sudo $0 $*)"
    if [[ $iface == vcan* ]]; then
        virtual_can "$iface"
    else
        real_can "$iface" "$bitrate"
    fi
}

main "$@"
