"""The lockstep link's two transports: TCP (two machines) and the Unix-domain name beside the
TCP port (the SITL and the autopilot on one machine, what ``rov-sitl`` uses), real sockets."""
from __future__ import annotations

import select
import socket

from autopilot.links.sim_link import SimLink
from autopilot.protocol.sitl_link import SITL_COMPID, SITL_SYSID
from autopilot.protocol.transport import local_address, new_parser
from sitl.link import LockstepServer


def _tick(server: LockstepServer, link: SimLink, t_us: int) -> None:
    """One exchange: a HIL_SENSOR out, its HIL_ACTUATOR_CONTROLS echo back."""
    mav = new_parser(SITL_SYSID, SITL_COMPID)
    marker = mav.hil_sensor_encode(t_us, *[0.0] * 13, 0x3F, 0).pack(mav)
    assert server.send(marker)
    got = []
    for _ in range(100):
        got += _read_ready(link)
        if got:
            break
    assert [m.get_type() for m in got] == ["HIL_SENSOR"] and got[0].time_usec == t_us
    link.send_actuators(t_us, [0.5] * 16, 128, 1)
    replies = []
    for _ in range(100):
        replies += server.receive(1.0) or []
        if replies:
            break
    assert replies[0].get_type() == "HIL_ACTUATOR_CONTROLS" and replies[0].time_usec == t_us


def _read_ready(link: SimLink) -> list:
    return link.read() if select.select([link], [], [], 1.0)[0] else []


def test_the_autopilot_on_the_same_machine_links_over_the_unix_name_then_over_tcp():
    server = LockstepServer(port=0)
    local, remote = SimLink(port=server.port, local=True), SimLink(port=server.port)
    try:
        assert local.connect(1.0) and server.accept(1.0)
        assert local.stream.family == socket.AF_UNIX and server.stream.family == socket.AF_UNIX
        assert local.where == f"SITL @osmc-rov-lockstep-{server.port}"
        _tick(server, local, 5000)
        assert remote.connect(1.0) and server.accept(1.0)      # a new autopilot replaces it
        assert server.stream.family == socket.AF_INET and server.connections == 2
        assert local.read() is None                             # the old link was closed
        _tick(server, remote, 10000)
    finally:
        for end in (local, remote, server):
            end.close()


def test_no_sitl_behind_the_unix_name_is_a_failed_attempt_not_a_crash():
    server = LockstepServer(port=0)
    port = server.port
    server.close()                              # its name goes with its listener
    link = SimLink(port=port, local=True)
    assert not link.connect(0.0) and not link.connected
    probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        probe.bind(local_address(port))         # free again
    finally:
        probe.close()
