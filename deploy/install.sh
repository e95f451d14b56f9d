#!/usr/bin/env bash
# Install osmc-rov on a Raspberry Pi (64-bit Raspberry Pi OS), from a checkout of the repo:
#
#   sudo deploy/install.sh
#
# Creates the system user rov (in dialout, for the UARTs), a venv in /opt/osmc-rov/.venv with
# the repo pip-installed into it, /etc/osmc-rov from config/pi (files already there are kept:
# they are yours), and the systemd units, enabled but not started. Safe to run again after a
# `git pull`: it reinstalls the package and restarts the autopilot if it was running.
# docs/deploy_pi.md is the whole procedure.
set -euo pipefail

readonly PREFIX=/opt/osmc-rov
readonly ETC=/etc/osmc-rov
readonly UNIT_DIR=/etc/systemd/system
readonly USER_NAME=rov
readonly UNITS=(osmc-rov-can.service osmc-rov-autopilot.service)
REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
readonly REPO

say() {
    echo "install.sh: $*"
}

require_root() {
    if [[ $EUID -ne 0 ]]; then
        echo "install.sh: run as root: sudo $0" >&2
        exit 1
    fi
}

system_packages() {
    say "system packages (python3-venv, can-utils, iproute2)"
    apt-get update
    apt-get install -y --no-install-recommends python3-venv python3-pip can-utils iproute2
}

service_user() {
    if ! id -u "$USER_NAME" >/dev/null 2>&1; then
        say "creating system user $USER_NAME"
        useradd --system --user-group --home-dir /var/lib/osmc-rov --no-create-home \
            --shell /usr/sbin/nologin "$USER_NAME"
    fi
    usermod --append --groups dialout "$USER_NAME"
}

python_env() {
    if [[ ! -x $PREFIX/.venv/bin/python ]]; then
        say "creating $PREFIX/.venv"
        install -d -m 0755 "$PREFIX"
        python3 -m venv "$PREFIX/.venv"
    fi
    # pip always reinstalls from a local folder, so a re-run picks up new commits
    say "installing osmc-rov from $REPO"
    "$PREFIX/.venv/bin/pip" install --quiet "$REPO"
    install -m 0755 "$REPO/deploy/can-up.sh" "$PREFIX/can-up.sh"
    install -D -m 0644 "$REPO/docs/deploy_pi.md" "$PREFIX/docs/deploy_pi.md"
}

vehicle_config() {
    install -d -m 0755 "$ETC"
    local src dest
    for src in "$REPO"/config/pi/*.yaml; do
        dest=$ETC/$(basename "$src")
        if [[ -e $dest ]]; then
            say "keeping $dest"
        else
            install -m 0644 "$src" "$dest"
            say "installed $dest"
        fi
    done
}

systemd_units() {
    local unit
    for unit in "${UNITS[@]}"; do
        install -m 0644 "$REPO/deploy/systemd/$unit" "$UNIT_DIR/$unit"
    done
    systemctl daemon-reload
    systemctl enable "${UNITS[@]}"
    systemctl try-restart osmc-rov-autopilot.service
}

main() {
    require_root
    system_packages
    service_user
    python_env
    vehicle_config
    systemd_units
    say "done. Edit $ETC/autopilot.yaml, then: sudo systemctl start osmc-rov-can osmc-rov-autopilot"
    say "and follow it with: journalctl -u osmc-rov-autopilot -f"
}

main "$@"
