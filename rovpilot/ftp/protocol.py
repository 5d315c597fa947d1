"""The MAVLink FTP payload codec: the 12-byte header, opcodes and error codes of
https://mavlink.io/en/services/ftp.html, carried in the 251-byte ``payload`` of
FILE_TRANSFER_PROTOCOL (message 110). No I/O here."""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from enum import IntEnum

PAYLOAD_LEN = 251  # FILE_TRANSFER_PROTOCOL.payload
HEADER_LEN = 12
MAX_DATA = PAYLOAD_LEN - HEADER_LEN  # 239 data bytes per packet
_HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst, pad, offset


class Op(IntEnum):
    """FTP opcodes (MAV_FTP_OPCODE). 16 is ArduPilot's ListDirectoryWithTime extension."""

    NONE = 0
    TERMINATE_SESSION = 1
    RESET_SESSIONS = 2
    LIST_DIRECTORY = 3
    OPEN_FILE_RO = 4
    READ_FILE = 5
    CREATE_FILE = 6
    WRITE_FILE = 7
    REMOVE_FILE = 8
    CREATE_DIRECTORY = 9
    REMOVE_DIRECTORY = 10
    OPEN_FILE_WO = 11
    TRUNCATE_FILE = 12
    RENAME = 13
    CALC_FILE_CRC32 = 14
    BURST_READ_FILE = 15
    LIST_DIRECTORY_WITH_TIME = 16
    ACK = 128
    NAK = 129


class Err(IntEnum):
    """FTP error codes (MAV_FTP_ERR), the first data byte of a NAK."""

    NONE = 0
    FAIL = 1
    FAIL_ERRNO = 2
    INVALID_DATA_SIZE = 3
    INVALID_SESSION = 4
    NO_SESSIONS_AVAILABLE = 5
    EOF = 6
    UNKNOWN_COMMAND = 7
    FILE_EXISTS = 8
    FILE_PROTECTED = 9
    FILE_NOT_FOUND = 10


class FtpDecodeError(ValueError):
    """A payload too short to carry an FTP header (it cannot even be answered)."""


@dataclass(frozen=True)
class FtpPacket:
    """One FTP request or reply. ``size`` is the header's size field as sent; ``data``
    is at most ``size`` bytes (fewer when the payload is shorter than ``size`` says)."""

    seq: int
    session: int
    opcode: int
    size: int
    req_opcode: int = 0
    burst_complete: int = 0
    offset: int = 0
    data: bytes = b""

    @classmethod
    def decode(cls, payload: bytes) -> FtpPacket:
        """Parse a FILE_TRANSFER_PROTOCOL payload (raises ``FtpDecodeError`` if shorter
        than the 12-byte header)."""
        if len(payload) < HEADER_LEN:
            raise FtpDecodeError(f"{len(payload)} bytes: shorter than the FTP header")
        seq, session, opcode, size, req_opcode, burst, _pad, offset = _HEADER.unpack_from(
            payload)
        data = bytes(payload[HEADER_LEN:HEADER_LEN + size])
        return cls(seq, session, opcode, size, req_opcode, burst, offset, data)

    @property
    def size_valid(self) -> bool:
        """The size field fits the packet and the data actually carried."""
        return self.size <= MAX_DATA and len(self.data) == self.size

    def encode(self) -> bytes:
        """The 251-byte payload (data zero-padded)."""
        if len(self.data) > MAX_DATA:
            raise ValueError(f"{len(self.data)} data bytes: at most {MAX_DATA} fit")
        head = _HEADER.pack(self.seq & 0xFFFF, self.session & 0xFF, self.opcode & 0xFF,
                            self.size & 0xFF, self.req_opcode & 0xFF,
                            self.burst_complete & 0xFF, 0, self.offset & 0xFFFFFFFF)
        return (head + self.data).ljust(PAYLOAD_LEN, b"\0")


def reply_to(request: FtpPacket, *, session: int | None = None, data: bytes = b"",
             offset: int | None = None, seq_step: int = 1, burst_complete: int = 0
             ) -> FtpPacket:
    """An ACK for ``request``: seq = request seq + ``seq_step``, req_opcode = the request's
    opcode, its session and offset echoed unless given."""
    return FtpPacket(seq=(request.seq + seq_step) & 0xFFFF,
                     session=request.session if session is None else session,
                     opcode=Op.ACK, size=len(data), req_opcode=request.opcode & 0xFF,
                     burst_complete=burst_complete,
                     offset=request.offset if offset is None else offset, data=data)


def nak_to(request: FtpPacket, error: Err, *, errno_value: int | None = None,
           offset: int | None = None, seq_step: int = 1, burst_complete: int = 0
           ) -> FtpPacket:
    """A NAK for ``request`` carrying ``error`` (and the errno byte for FAIL_ERRNO)."""
    data = bytes([error]) if errno_value is None else bytes([Err.FAIL_ERRNO,
                                                             errno_value & 0xFF])
    ack = reply_to(request, data=data, offset=offset, seq_step=seq_step,
                   burst_complete=burst_complete)
    return FtpPacket(ack.seq, ack.session, Op.NAK, ack.size, ack.req_opcode,
                     ack.burst_complete, ack.offset, ack.data)


def crc32(data: bytes) -> int:
    """CRC32 as ArduPilot's CalcFileCRC32 reports it (reflected table, seed 0, no final
    inversion), which is what MAVProxy's ``ftp crc``/``crccmp`` compare against."""
    return zlib.crc32(data, 0xFFFFFFFF) ^ 0xFFFFFFFF
