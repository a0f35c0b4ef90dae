"""MAVLink FTP (FILE_TRANSFER_PROTOCOL): the SITL serves no files, and says so at once.

The vehicle does not advertise MAV_PROTOCOL_CAPABILITY_FTP (``sitl.telemetry.autopilot_version``),
yet ground stations ask: MAVProxy's param module first fetches ``@PARAM/param.pck`` over MAVFTP
whatever the capabilities say, and falls back to PARAM_REQUEST_LIST only when that transfer fails;
unanswered, it retries for seconds and prints ``FTP: request timed out``. So every request is
answered with a NAK, which ends the client's transfer at once (MAVProxy then fetches the
parameters the plain way).

The payload (MAVLink FTP, mavlink.io/en/services/ftp.html), little-endian: seq_number uint16,
session uint8, opcode uint8, size uint8, req_opcode uint8, burst_complete uint8, padding uint8,
offset uint32, then ``size`` data bytes. A reply carries the request's seq_number + 1, its session,
opcode MAV_FTP_OPCODE_NAK, req_opcode the request's opcode, and one data byte, the error:
MAV_FTP_ERR_UNKNOWNCOMMAND, what a server answers for a command it does not implement. (Not
MAV_FTP_ERR_FAIL: MAVProxy takes that, after a retry, for "the file is open already".)
Replies (ACK / NAK) that reach us are no requests and get nothing.
"""
from __future__ import annotations

import struct

HEADER = struct.Struct("<HBBBBBBI")  # seq_number, session, opcode, size, req_opcode, burst_complete, padding, offset
PAYLOAD_LEN = 251  # FILE_TRANSFER_PROTOCOL.payload: the header and 239 data bytes


def parse_header(payload) -> dict:
    """The header fields of a FILE_TRANSFER_PROTOCOL payload, by name."""
    seq, session, opcode, size, req_opcode, burst_complete, _, offset = HEADER.unpack(bytes(payload[:HEADER.size]))
    return {"seq_number": seq, "session": session, "opcode": opcode, "size": size, "req_opcode": req_opcode,
            "burst_complete": burst_complete, "offset": offset, "data": bytes(payload[HEADER.size:HEADER.size + size])}


def ftp_reply(dialect, msg) -> list:
    """The answer to one FILE_TRANSFER_PROTOCOL message: a NAK (unsupported) for a request, nothing for
    a reply; addressed to its sender."""
    request = parse_header(msg.payload)
    if request["opcode"] in (dialect.MAV_FTP_OPCODE_ACK, dialect.MAV_FTP_OPCODE_NAK):
        return []
    header = HEADER.pack((request["seq_number"] + 1) % 0x10000, request["session"], dialect.MAV_FTP_OPCODE_NAK, 1,
                         request["opcode"], 0, 0, 0)
    payload = (header + bytes([dialect.MAV_FTP_ERR_UNKNOWNCOMMAND])).ljust(PAYLOAD_LEN, b"\0")
    return [dialect.MAVLink_file_transfer_protocol_message(msg.target_network, msg.get_srcSystem(),
                                                           msg.get_srcComponent(), list(payload))]
