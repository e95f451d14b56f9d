"""One ground station in command: ArduSub's SYSID_MYGCS and SYSID_ENFORCE (config/autopilot.yaml),
applied by the MAVLink surface before a message reaches a protocol module.

Sources: ArduPilot libraries/GCS_MAVLink/GCS_Common.cpp (``accept_packet``, ``handle_heartbeat``,
``handle_manual_control``, ``sysid_mygcs_seen``) and ArduSub (failsafe_gcs_check on the last
time the GCS was seen, GCS_Mavlink.cpp's MANUAL_CONTROL "Only accept control from our gcs").

Always, whatever SYSID_ENFORCE says (as ArduSub):
- HEARTBEAT feeds the GCS failsafe only from SYSID_MYGCS (ArduPilot's ``handle_heartbeat``: the
  sender's system id decides, not its MAV_TYPE). Any other heartbeat is heard and ignored.
- MANUAL_CONTROL is taken only from SYSID_MYGCS, and it counts as that GCS's heartbeat for the
  failsafe (ArduSub: "a manual control message is considered to be a 'heartbeat'"). From
  anyone else it is dropped. RC_CHANNELS_OVERRIDE likewise (GCS_MAVLink_Sub.cpp "Only accept
  control from our gcs"; ``handle_rc_channels_override`` calls ``sysid_mygcs_seen``).

With SYSID_ENFORCE = 1. ArduPilot's ``accept_packet`` drops *every* message from another system
id (except RADIO / RADIO_STATUS, which this vehicle does not handle, and its own system id's
components). Here the others keep what a read-only ground station needs, as the issue asks
("others still get telemetry and can read"); per message:

- taken from anyone (reads; none changes the vehicle or what another GCS receives):
  HEARTBEAT (not for the failsafe, above), PARAM_REQUEST_LIST, PARAM_REQUEST_READ,
  MISSION_REQUEST_LIST, MISSION_REQUEST_INT, MISSION_REQUEST, MISSION_ACK (it ends the sender's
  own download; an upload belongs to its sender, autopilot/mavlink/mission.py, so another
  system's ACK cannot cancel SYSID_MYGCS's upload), and three read-only commands:
  MAV_CMD_REQUEST_MESSAGE, MAV_CMD_GET_MESSAGE_INTERVAL, MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
  (QGroundControl's connection sequence asks for AUTOPILOT_VERSION first).
- refused, with the answer the protocol has for a refusal (ArduPilot drops them silently; an
  answer lets a second operator see why nothing happened and stops its retries):
  COMMAND_LONG / COMMAND_INT (any other command) -> COMMAND_ACK DENIED; SET_MODE ->
  COMMAND_ACK(11) DENIED; PARAM_SET -> PARAM_VALUE with the unchanged value (known names only,
  as a refused write); MISSION_COUNT, MISSION_ITEM(_INT), MISSION_CLEAR_ALL ->
  MISSION_ACK DENIED; MISSION_SET_CURRENT -> the unchanged MISSION_CURRENT. Only messages
  addressed to this vehicle (or broadcast) are answered.
- dropped without an answer (streams and setpoints have no acknowledgement):
  MANUAL_CONTROL, SET_POSITION_TARGET_LOCAL_NED, SET_POSITION_TARGET_GLOBAL_INT,
  REQUEST_DATA_STREAM (it sets the rates every GCS receives: a write), and every other message.
- The vehicle's own system id gets no exemption: this vehicle has no MAVLink companion, and a
  spoofed sysid 1 would otherwise walk around the filter.

Parameters are read at each message, so a PARAM_SET of SYSID_ENFORCE or SYSID_MYGCS applies to
the next message. While enforcement is off anyone may turn it on (ArduPilot too); once on,
only SYSID_MYGCS can turn it off or move it. MAVLink signing (another module) authenticates the
sender; this filter only trusts the system id.
"""
from __future__ import annotations

from collections import Counter

from autopilot.mavlink.gcs_link import addressed_to
from autopilot.protocol.mavlink_dialect import mavlink

READS = frozenset(("HEARTBEAT", "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "MISSION_REQUEST_LIST",
                   "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"))
READ_COMMANDS = frozenset((mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL,
                           mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES))
MY_GCS_ONLY = frozenset(("MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE"))          # whatever SYSID_ENFORCE says (ArduSub)
MISSION_WRITES = frozenset(("MISSION_COUNT", "MISSION_ITEM", "MISSION_ITEM_INT",
                            "MISSION_CLEAR_ALL"))


class GcsFilter:
    """Which sender may do what. ``params``: the core's ParameterStore (SYSID_MYGCS,
    SYSID_ENFORCE); a table without them means 255 and 0, ArduSub's defaults."""

    def __init__(self, params, sysid: int = 1, compid: int = 1):
        self.params = params
        self.sysid, self.compid = sysid, compid
        self.refused: Counter = Counter()          # by message type

    def my_gcs(self) -> int:
        return int(self.params.get("SYSID_MYGCS")) if "SYSID_MYGCS" in self.params else 255

    def enforced(self) -> bool:
        return "SYSID_ENFORCE" in self.params and int(self.params.get("SYSID_ENFORCE")) == 1

    def from_my_gcs(self, msg) -> bool:
        return msg.get_srcSystem() == self.my_gcs()

    def allows(self, msg) -> bool:
        """Is this message taken from its sender (see the module docstring)?"""
        if self.from_my_gcs(msg):
            return True
        kind = msg.get_type()
        if kind in MY_GCS_ONLY:
            return False
        if not self.enforced():
            return True
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            return getattr(msg, "command", None) in READ_COMMANDS
        return kind in READS

    def refusal(self, msg, mav, params, mission) -> list:
        """The answer to a refused message (``params``, ``mission``: the surface's protocol
        modules, for the unchanged value and the unchanged current item)."""
        kind = msg.get_type()
        self.refused[kind] += 1
        if not addressed_to(msg, self.sysid, self.compid):
            return []
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            return [mav.command_ack_encode(msg.command, mavlink.MAV_RESULT_DENIED, 0, 0, *src)]
        if kind == "SET_MODE":
            return [mav.command_ack_encode(mavlink.MAVLINK_MSG_ID_SET_MODE,
                                           mavlink.MAV_RESULT_DENIED, 0, 0, *src)]
        if kind == "PARAM_SET":
            return params.current_value(msg)
        if kind in MISSION_WRITES:
            return [mav.mission_ack_encode(src[0], src[1], mavlink.MAV_MISSION_DENIED,
                                           getattr(msg, "mission_type", 0))]
        if kind == "MISSION_SET_CURRENT":
            return [mission.mission_current()]
        return []
