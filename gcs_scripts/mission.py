"""rov-mission: build survey missions, and upload / download / clear / start them on the vehicle.

    rov-mission build --preset comb --wpl comb.waypoints --plan comb.plan --preview comb.png
    rov-mission build --width 40 --height 60 --spacing 5 --heading 30 --depth 8 \\
        --turn-radius 2 --speed 0.5 --surface-at-end --wpl survey.waypoints
    rov-mission preview survey.waypoints --out survey.png
    rov-mission upload survey.waypoints          # or a QGroundControl .plan
    rov-mission download back.waypoints          # .plan when the name ends in .plan
    rov-mission clear
    rov-mission start [--no-arm] [--no-follow]

The vehicle commands talk MAVLink 2 to ``--connect`` (default udpin:127.0.0.1:14540: the
autopilot sends there and answers whoever talks to it) through gcs_scripts/mission_client.py
(the link) and the modules on it (mission_transfer, vehicle_commands, mission_follow).
``start`` downloads the mission (to know its last item), sets item 1 current (``--resume``
keeps the vehicle's), arms (retrying while the vehicle answers TEMPORARILY_REJECTED, up to
``--arm-wait``), sets AUTO, sends MISSION_START and follows MISSION_CURRENT /
MISSION_ITEM_REACHED with a progress bar until the last item, a disarm or a mode change; it
keeps sending a GCS HEARTBEAT meanwhile (the vehicle's GCS failsafe disarms 5 s after the
last one, so the vehicle disarms a few seconds after ``start --no-follow`` exits).
Exit status: 0 done, 1 refused / timed out / mission not completed, 2 bad arguments or files.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from autopilot.protocol.signing import read_key
from gcs_scripts import mission_client as mc
from gcs_scripts import signing_setup
from gcs_scripts import mission_follow, mission_transfer, vehicle_commands
from gcs_scripts.mission_files import (MissionFileError, format_wpl, read_mission, write_mission,
                                       write_plan, write_wpl)

EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2


def say(msg: str) -> None:
    LINE.end()
    print(f"[rov-mission] {msg}", file=sys.stderr, flush=True)


def _pair(text: str, what: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} must be two numbers A,B, got {text!r}")
    if not (math.isfinite(a) and math.isfinite(b)):
        raise argparse.ArgumentTypeError(f"{what} must be finite, got {text!r}")
    return a, b


def _latlon(text: str):
    lat, lon = _pair(text, "--origin")
    if abs(lat) > 90 or abs(lon) > 180:
        raise argparse.ArgumentTypeError(f"--origin {text}: latitude must lie in [-90, 90], "
                                         "longitude in [-180, 180]")
    return lat, lon


def _offset(text: str):
    return _pair(text, "--offset")


# ------------------------------------------------------------------------ build / preview

def cmd_build(a) -> int:
    from gcs_scripts import survey as sv

    rect = {"width": a.width, "height": a.height, "spacing": a.spacing, "heading": a.heading,
            "offset": a.offset}
    try:
        if a.preset == "comb":
            given = [f"--{k}" for k, v in rect.items() if v is not None]
            if given:
                say(f"--preset comb fixes the rectangle (Eq. 45): drop {' '.join(given)}")
                return EXIT_USAGE
            s = sv.comb_preset(speed_mps=0.2 if a.speed is None else a.speed,
                               turn_radius_m=a.turn_radius or 1.0,
                               terrain_step_m=a.terrain_step or 0.5,
                               surface_at_end=True if a.surface_at_end is None
                               else a.surface_at_end,
                               depth_m=a.depth)
        else:
            missing = [f"--{k}" for k in ("width", "height", "spacing") if rect[k] is None]
            if missing:
                say(f"a lawnmower needs {' '.join(missing)} (or use --preset comb)")
                return EXIT_USAGE
            depth = None if a.terrain_profile else (5.0 if a.depth is None else a.depth)
            s = sv.Survey(width_m=a.width, height_m=a.height, spacing_m=a.spacing,
                          heading_deg=a.heading or 0.0, offset_ned=a.offset or (0.0, 0.0),
                          depth_m=depth, terrain_step_m=a.terrain_step or 1.0,
                          min_depth_m=a.min_depth, max_depth_m=a.max_depth,
                          turn_radius_m=a.turn_radius or sv.DEFAULT_TURN_RADIUS_M,
                          speed_mps=a.speed, surface_at_end=bool(a.surface_at_end))
    except ValueError as e:
        say(str(e))
        return EXIT_USAGE
    items = s.items(a.origin)
    wps = s.waypoints()
    depths = [w[2] for w in wps]
    speed = f"speed {s.speed_mps:g} m/s, " if s.speed_mps else ""
    say(f"{len(items)} items: home, {speed}{len(wps)} waypoints on {len(s.passes())} passes, "
        f"depth {min(depths):.2f}..{max(depths):.2f} m"
        f"{', surface at the end' if s.surface_at_end else ''}")
    cruise = s.speed_mps or sv.DEFAULT_SPEED_MPS
    if s.turn_radius_m != sv.DEFAULT_TURN_RADIUS_M:
        say(f"turn radius {s.turn_radius_m:g} m: a mission item cannot carry it; set the "
            f"vehicle's WP_RADIUS_M to {s.turn_radius_m:g} to fly the previewed path")
    if a.wpl:
        write_wpl(a.wpl, items)
        say(f"wrote {a.wpl}")
    if a.plan:
        write_plan(a.plan, items, cruise)
        say(f"wrote {a.plan}")
    if a.preview:
        tr = sv.preview(items, a.preview, s.turn_radius_m, cruise, rectangle=s.corners())
        say(f"wrote {a.preview}: path {tr.length_m:.1f} m, about {tr.duration_s:.0f} s")
    if not (a.wpl or a.plan or a.preview):
        sys.stdout.write(format_wpl(items))
    return EXIT_OK


def _read(path):
    """The items of a mission file, or None once its error is said."""
    try:
        return read_mission(path)
    except MissionFileError as e:
        say(str(e))
        return None


def cmd_preview(a) -> int:
    from gcs_scripts import survey as sv
    items = _read(a.file)
    if items is None:
        return EXIT_USAGE
    try:
        tr = sv.preview(items, a.out, a.turn_radius, a.speed)
    except ValueError as e:          # nothing to fly, or an item the vehicle would refuse
        say(str(e))
        return EXIT_USAGE
    say(f"wrote {a.out}: {len(items)} items, path {tr.length_m:.1f} m, "
        f"about {tr.duration_s:.0f} s")
    return EXIT_OK


# ------------------------------------------------------------------------ vehicle commands

class _StatusLine:
    """One rewritable stderr line for progress; other output first ends it."""

    def __init__(self):
        self.open = False

    def show(self, text: str) -> None:
        print(f"\r{text}", end="", file=sys.stderr, flush=True)
        self.open = True

    def end(self) -> None:
        if self.open:
            print(file=sys.stderr, flush=True)
            self.open = False

    def counter(self, prefix: str):
        def show(done, total):
            self.show(f"{prefix} {done}/{total}")
            if done >= total:
                self.end()
        return show


LINE = _StatusLine()


def _show_text(severity: int, text: str) -> None:
    LINE.end()
    name = mc.enum_name("MAV_SEVERITY", severity).removeprefix("MAV_SEVERITY_")
    print(f"[vehicle {name}] {text}", file=sys.stderr, flush=True)


def _signing_key(a) -> bytes | None:
    if not a.signing_key:
        return None
    try:
        return read_key(a.signing_key)
    except (OSError, ValueError) as e:
        raise mc.MavlinkError(f"--signing-key: {e}") from None


def cmd_signing(a) -> int:
    if a.action == "setup" and not a.key_file:
        say("error: signing setup needs --key-file (where the new key is kept)")
        return 2
    with _connect(a) as conn:
        if a.action == "setup":
            key = signing_setup.setup(conn, Path(a.key_file), a.passphrase)
            say(f"signing on: key {key[:8]}... in {a.key_file} (mode 0600); use it with "
                f"--signing-key {a.key_file}")
            say("QGroundControl / MAVProxy: give them the same passphrase"
                if a.passphrase is not None else
                f"MAVProxy: signing key {key} (hex); QGroundControl takes the 64 hex digits")
        else:
            signing_setup.remove(conn, Path(a.key_file) if a.key_file else None)
            say("signing off")
    return 0


class _connect:
    """``with _connect(args) as conn``: the link to the vehicle, closed on the way out."""

    def __init__(self, a):
        self.a = a

    def __enter__(self):
        a = self.a
        say(f"waiting for the vehicle on {a.connect} ...")
        self.conn = mc.connect(a.connect, a.timeout, on_text=_show_text,
                               signing_key=_signing_key(a))
        say(f"vehicle: system {self.conn.target_system}, component {self.conn.target_component}")
        return self.conn

    def __exit__(self, *exc):
        self.conn.close()
        return False


def cmd_upload(a) -> int:
    items = _read(a.file)
    if items is None:
        return EXIT_USAGE
    with _connect(a) as conn:
        result = mission_transfer.upload(conn, items, LINE.counter("uploaded"),
                                         a.msg_timeout, a.retries)
    say(f"{result}: {len(items)} items (home + {max(0, len(items) - 1)})")
    return EXIT_OK


def cmd_download(a) -> int:
    with _connect(a) as conn:
        items = mission_transfer.download(conn, LINE.counter("downloaded"), a.msg_timeout,
                                          a.retries)
    write_mission(a.file, items)
    say(f"wrote {a.file}: {len(items)} items")
    return EXIT_OK


def cmd_clear(a) -> int:
    with _connect(a) as conn:
        say(mission_transfer.clear(conn, a.msg_timeout, a.retries) + ": mission cleared")
    return EXIT_OK


def cmd_set_current(a) -> int:
    with _connect(a) as conn:
        seq = mission_transfer.set_current(conn, a.seq, a.msg_timeout, a.retries)
        say(f"current item: {seq}")
    return EXIT_OK


def cmd_start(a) -> int:
    with _connect(a) as conn:
        return _start(a, conn)


def _start(a, conn) -> int:
    items = mission_transfer.download(conn, None, a.msg_timeout, a.retries)
    if len(items) <= 1:
        say("no mission on the vehicle: upload one first (rov-mission upload FILE)")
        return EXIT_FAIL
    last = len(items) - 1
    if not a.resume:
        # from the first item: a vehicle that resumes at its current item (ArduPilot does
        # unless the mission had completed) would otherwise carry on where it stopped
        mission_transfer.set_current(conn, 1, a.msg_timeout, a.retries)
    if not a.no_arm:
        vehicle_commands.arm(conn, a.force_arm, a.msg_timeout, a.retries, wait_s=a.arm_wait)
        say("armed")
    vehicle_commands.set_mode(conn, mc.AUTO, a.msg_timeout, a.retries)
    say("mode AUTO")
    vehicle_commands.start(conn, 0, 0, a.msg_timeout, a.retries)
    say(f"mission started: {last} items")
    if a.no_follow:
        return EXIT_OK

    def bar(current, reached, last_seq):
        LINE.show(mission_follow.progress_bar(current, reached, last_seq))

    try:
        res = mission_follow.follow(conn, last, bar, a.follow_timeout)
    except KeyboardInterrupt:
        say("stopped following; the vehicle carries on with its mission")
        return 130
    say(f"{res.outcome}{': ' + res.detail if res.detail else ''} "
        f"(reached {max(res.reached, 0)}/{last})")
    return EXIT_OK if res.completed else EXIT_FAIL


# ------------------------------------------------------------------------ parser

def _add_build(sub) -> None:
    """The build subcommand's arguments."""
    b = sub.add_parser("build", help="build a survey mission (WPL, .plan, preview PNG)")
    b.add_argument("--preset", choices=["comb"],
                   help="the paper's comb cruise (Eq. 45): dive, 3 passes, surface")
    b.add_argument("--origin", type=_latlon, default=(36.07, 120.38), metavar="LAT,LON",
                   help="home, on the surface (default: the scenarios' 36.07,120.38)")
    b.add_argument("--offset", type=_offset, default=None, metavar="N,E",
                   help="first corner of the rectangle from the origin, metres (default 0,0)")
    b.add_argument("--width", type=float, help="cross-track side (m): passes step across it")
    b.add_argument("--height", type=float, help="along-track side (m): the pass length")
    b.add_argument("--spacing", type=float, help="distance between passes (m)")
    b.add_argument("--heading", type=float, default=None, metavar="DEG",
                   help="direction of the first pass, from north clockwise (default 0)")
    d = b.add_mutually_exclusive_group()
    d.add_argument("--depth", type=float, help="constant depth (m, default 5)")
    d.add_argument("--terrain-profile", action="store_true",
                   help="depth 6 - 4 cos(0.1 pi) + 5 sin(0.1 pi x) + 4 cos(0.1 pi y) (Eq. 45)")
    b.add_argument("--terrain-step", type=float, default=None, metavar="M",
                   help="waypoint spacing along a pass for the terrain profile (default 1, "
                        "comb 0.5)")
    b.add_argument("--min-depth", type=float, default=0.5, help="terrain clamp (m, default 0.5)")
    b.add_argument("--max-depth", type=float, default=100.0,
                   help="terrain clamp (m, default 100: FENCE_ALT_MIN)")
    b.add_argument("--turn-radius", type=float, default=None, metavar="M",
                   help="Dubins turn radius for the preview (the vehicle's WP_RADIUS_M; "
                        "default 1)")
    b.add_argument("--speed", type=float, default=None, metavar="M/S",
                   help="emit DO_CHANGE_SPEED (comb: 0.2, the paper's pass speed)")
    b.add_argument("--surface-at-end", action=argparse.BooleanOptionalAction, default=None,
                   help="end with NAV_LAND (= surface; comb: on)")
    b.add_argument("--wpl", help="write QGC WPL 110 here")
    b.add_argument("--plan", help="write a QGroundControl .plan here")
    b.add_argument("--preview", metavar="PNG", help="draw waypoints and Dubins path here")
    b.set_defaults(func=cmd_build)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rov-mission", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    _add_build(sub)

    v = sub.add_parser("preview", help="draw a mission file's Dubins path")
    v.add_argument("file")
    v.add_argument("--out", required=True, metavar="PNG")
    v.add_argument("--turn-radius", type=float, default=1.0, metavar="M")
    v.add_argument("--speed", type=float, default=0.5, metavar="M/S",
                   help="speed before any DO_CHANGE_SPEED (the vehicle's WPNAV_SPEED)")
    v.set_defaults(func=cmd_preview)

    def link(sp):
        sp.add_argument("--connect", default=mc.DEFAULT_URL, metavar="URL",
                        help=f"pymavlink URL (default {mc.DEFAULT_URL})")
        sp.add_argument("--timeout", type=float, default=10.0, metavar="S",
                        help="wait this long for the vehicle's HEARTBEAT (default 10)")
        sp.add_argument("--msg-timeout", type=float, default=mc.TIMEOUT_S, metavar="S",
                        help="protocol timeout per answer (default 1.5, mavlink.io)")
        sp.add_argument("--retries", type=int, default=mc.RETRIES,
                        help="protocol retries (default 5, mavlink.io)")
        sp.add_argument("--signing-key", default=None, metavar="FILE|HEX",
                        help="sign with this MAVLink 2 key (a key file or 64 hex digits)")
        return sp

    u = link(sub.add_parser("upload", help="upload a WPL or .plan file"))
    u.add_argument("file")
    u.set_defaults(func=cmd_upload)
    dl = link(sub.add_parser("download", help="download the mission to a file"))
    dl.add_argument("file")
    dl.set_defaults(func=cmd_download)
    c = link(sub.add_parser("clear", help="clear the vehicle's mission"))
    c.set_defaults(func=cmd_clear)
    sc = link(sub.add_parser("set-current", help="set the current mission item"))
    sc.add_argument("seq", type=int)
    sc.set_defaults(func=cmd_set_current)
    g = link(sub.add_parser("signing", help="MAVLink 2 signing: install a key on the "
                                            "vehicle and in a key file, or remove it"))
    g.add_argument("action", choices=["setup", "remove"])
    g.add_argument("--key-file", default=None, metavar="FILE",
                   help="setup: where the new key goes (JSON, 0600); remove: marked off")
    g.add_argument("--passphrase", default=None,
                   help="setup: the key is SHA-256 of this (as MAVProxy and QGC make it; "
                        "default: a random key)")
    g.set_defaults(func=cmd_signing)
    s = link(sub.add_parser("start", help="arm, AUTO, MISSION_START, follow the progress"))
    s.add_argument("--no-arm", action="store_true", help="do not arm (already armed)")
    s.add_argument("--resume", action="store_true",
                   help="carry on from the vehicle's current item (default: set item 1)")
    s.add_argument("--force-arm", action="store_true", help="arm skipping pre-arm checks")
    s.add_argument("--arm-wait", type=float, default=30.0, metavar="S",
                   help="retry arming while the vehicle answers TEMPORARILY_REJECTED "
                        "(default 30)")
    s.add_argument("--no-follow", action="store_true", help="return once the mission starts")
    s.add_argument("--follow-timeout", type=float, default=None, metavar="S",
                   help="stop following after S seconds")
    s.set_defaults(func=cmd_start)
    return p


def main(argv=None) -> int:
    a = build_parser().parse_args(argv)
    try:
        return a.func(a)
    except mc.MavlinkError as e:
        say(f"error: {e}")
        return EXIT_FAIL
    except KeyboardInterrupt:
        say("interrupted")
        return 130


if __name__ == "__main__":
    sys.exit(main())
