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
readonly STATE=/var/lib/osmc-rov
readonly KEY_FILE=$STATE/signing.json
readonly PASSPHRASE_FILE=$STATE/signing-passphrase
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
    # and without compiling (setup.py): no C compiler on the vehicle, the plain modules run
    say "installing osmc-rov from $REPO"
    OSMC_ROV_PURE_PYTHON=1 "$PREFIX/.venv/bin/pip" install --quiet "$REPO"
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

# MAVLink 2 signing on by default: a random passphrase, its SHA-256 as the key (what
# QGroundControl and MAVProxy make of a passphrase), in the autopilot's state folder, 0600.
# An existing key file is kept, also one that says signing is off ("key": null).
signing_key() {
    install -d -m 0750 -o "$USER_NAME" -g "$USER_NAME" "$STATE"
    if [[ -e $KEY_FILE ]]; then
        say "keeping $KEY_FILE"
        return
    fi
    local passphrase key
    passphrase=$(od -An -N16 -tx1 /dev/urandom | tr -d ' \n')
    key=$(printf '%s' "$passphrase" | sha256sum | cut -d' ' -f1)
    (
        umask 077
        printf '%s\n' "$passphrase" >"$PASSPHRASE_FILE"
        printf '{"format": "osmc-rov signing key", "version": 1, "key": "%s", "timestamp": 0}\n' \
            "$key" >"$KEY_FILE"
    )
    chown "$USER_NAME:$USER_NAME" "$KEY_FILE" "$PASSPHRASE_FILE"
    say "signing on: a new key in $KEY_FILE; its passphrase is in $PASSPHRASE_FILE"
    say "give the passphrase to QGroundControl (Application Settings, MAVLink signing key) or"
    say "to MAVProxy (signing key PASSPHRASE); read it with: sudo cat $PASSPHRASE_FILE"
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
    signing_key
    systemd_units
    say "done. Edit $ETC/autopilot.yaml, then: sudo systemctl start osmc-rov-can osmc-rov-autopilot"
    say "and follow it with: journalctl -u osmc-rov-autopilot -f"
}

main "$@"
