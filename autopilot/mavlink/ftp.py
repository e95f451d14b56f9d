"""MAVLink FTP (mavlink.io "File Transfer Protocol"), answered without a file system.

MAVProxy and QGroundControl ask for the parameter list over FILE_TRANSFER_PROTOCOL first
(OpenFileRO "@PARAM/param.pck", ArduPilot's packed parameter file) and fall back to
PARAM_REQUEST_LIST only on a NAK or after their timeout; silence cost every connect that
timeout. The vehicle holds no files, so every request gets its answer at once: a NAK (opcode
RspNak 129, req_opcode the request's, size 1, data[0] the error) with

- FileNotFound (10) for the operations on a path (ListDirectory, OpenFileRO, OpenFileWO,
  CreateFile, RemoveFile, CreateDirectory, RemoveDirectory, TruncateFile, Rename,
  CalcFileCRC32): there is no such file or directory;
- InvalidSession (4) for the operations on a session (TerminateSession, ReadFile, WriteFile,
  BurstReadFile): none can have been opened;
- UnknownCommand (7) for any other opcode.

ResetSessions gets the ACK (RspAck 128) the spec defines for it: there is nothing to reset.
The reply's seq_number is the request's + 1 and its session the request's (the spec). ACKs and
NAKs from elsewhere are not answered, nor requests for another system. Since nothing can be
read, MAV_PROTOCOL_CAPABILITY_FTP stays clear in AUTOPILOT_VERSION (telemetry_messages.py).
"""
from __future__ import annotations

import struct

from autopilot.mavlink.gcs_link import addressed_to

PAYLOAD_LEN = 251
_HEADER = struct.Struct("<HBBBBBBI")      # seq, session, opcode, size, req_opcode, burst, pad, offset

# opcodes
OP_TERMINATE_SESSION, OP_RESET_SESSIONS, OP_LIST_DIRECTORY, OP_OPEN_FILE_RO = 1, 2, 3, 4
OP_READ_FILE, OP_CREATE_FILE, OP_WRITE_FILE, OP_REMOVE_FILE = 5, 6, 7, 8
OP_CREATE_DIRECTORY, OP_REMOVE_DIRECTORY, OP_OPEN_FILE_WO, OP_TRUNCATE_FILE = 9, 10, 11, 12
OP_RENAME, OP_CALC_FILE_CRC32, OP_BURST_READ_FILE = 13, 14, 15
RSP_ACK, RSP_NAK = 128, 129

# NAK error codes
ERR_INVALID_SESSION, ERR_UNKNOWN_COMMAND, ERR_FILE_NOT_FOUND = 4, 7, 10

PATH_OPS = frozenset({OP_LIST_DIRECTORY, OP_OPEN_FILE_RO, OP_OPEN_FILE_WO, OP_CREATE_FILE,
                      OP_REMOVE_FILE, OP_CREATE_DIRECTORY, OP_REMOVE_DIRECTORY,
                      OP_TRUNCATE_FILE, OP_RENAME, OP_CALC_FILE_CRC32})
SESSION_OPS = frozenset({OP_TERMINATE_SESSION, OP_READ_FILE, OP_WRITE_FILE,
                         OP_BURST_READ_FILE})


def error_for(opcode: int) -> int:
    if opcode in PATH_OPS:
        return ERR_FILE_NOT_FOUND
    if opcode in SESSION_OPS:
        return ERR_INVALID_SESSION
    return ERR_UNKNOWN_COMMAND


def reply_payload(request: bytes) -> bytes | None:
    """The reply payload (251 bytes) to one request payload; None for an ACK / NAK."""
    data = bytes(request[:PAYLOAD_LEN]).ljust(PAYLOAD_LEN, b"\0")
    seq, session, opcode = _HEADER.unpack_from(data)[:3]
    if opcode in (RSP_ACK, RSP_NAK):
        return None
    if opcode == OP_RESET_SESSIONS:
        head = _HEADER.pack((seq + 1) & 0xFFFF, session, RSP_ACK, 0, opcode, 0, 0, 0)
        return head.ljust(PAYLOAD_LEN, b"\0")
    head = _HEADER.pack((seq + 1) & 0xFFFF, session, RSP_NAK, 1, opcode, 0, 0, 0)
    return (head + bytes([error_for(opcode)])).ljust(PAYLOAD_LEN, b"\0")


class FtpService:
    def __init__(self, mav, sysid: int = 1, compid: int = 1):
        self.mav = mav
        self.sysid, self.compid = sysid, compid

    def handle(self, msg) -> list:
        """FILE_TRANSFER_PROTOCOL -> its NAK (or the ResetSessions ACK), [] if not ours."""
        if not addressed_to(msg, self.sysid, self.compid):
            return []
        payload = reply_payload(bytes(msg.payload))
        if payload is None:
            return []
        return [self.mav.file_transfer_protocol_encode(0, msg.get_srcSystem(),
                                                       msg.get_srcComponent(), list(payload))]
