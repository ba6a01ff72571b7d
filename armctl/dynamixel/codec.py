"""Dynamixel Protocol 2.0 packet codec: CRC-16, byte stuffing, instruction and status packets.

Wire format (e-manual, https://emanual.robotis.com/docs/en/dxl/protocol2/):

    FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM... | CRC_L CRC_H

LEN counts INST, the (stuffed) parameters and the CRC. On transmission the byte after
every FF FF FD inside INST..PARAM gets an extra FD ("FF FF FD" -> "FF FF FD FD"), LEN
is taken after stuffing and the CRC is computed over the stuffed packet. Status packets
carry INST 0x55 and an ERR byte before the parameters: bit 7 is the hardware alert,
bits 0..6 an `ErrorCode`. Fast Sync/Bulk Read replies are one combined, unstuffed status
packet (`fast_read_status`).

The one codec of the project: the virtual bus builds and parses packets with it, and the
dynamixel-sdk work-arounds take its CRC and stuffing. Functions that take packet bytes also
take a list of ints, the form dynamixel-sdk holds packets in.
"""

from __future__ import annotations

import array
import enum
import functools
import sys
from collections.abc import Iterable, Iterator, Sequence
from typing import NamedTuple, TypeVar

import numpy as np

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
MAX_ID = 0xFC  # 252
STATUS = 0x55
ALERT = 0x80  # ERR bit 7: the device has a hardware error (see Hardware Error Status)
MAX_LENGTH = 1024  # longest LEN this codec accepts; longer headers are noise
# Byte positions in a packet: the header is 0..3; LEN is 2 bytes, little-endian; ERR is in
# status packets only. INSTRUCTION_INDEX is also the size of the header, ID and LEN.
ID_INDEX, LENGTH_INDEX, INSTRUCTION_INDEX, ERROR_INDEX = 4, 5, 7, 8
CRC_SIZE = 2
FAST_READ_OVERHEAD = 4  # bytes around each device's data in a Fast Sync/Bulk Read reply: ERR, ID, CRC

_STUFFING_PATTERN = b"\xff\xff\xfd"  # cannot overlap itself: it ends in FD and starts with FF
_STUFFED = _STUFFING_PATTERN + b"\xfd"

Body = TypeVar("Body", bytes, list)


class Instruction(enum.IntEnum):
    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    FACTORY_RESET = 0x06
    REBOOT = 0x08
    CLEAR = 0x10
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83
    FAST_SYNC_READ = 0x8A
    BULK_READ = 0x92
    BULK_WRITE = 0x93
    FAST_BULK_READ = 0x9A


class ErrorCode(enum.IntEnum):
    """ERR bits 0..6 of a status packet (`error_number`)."""

    NONE = 0
    RESULT_FAIL = 1
    INSTRUCTION = 2
    CRC = 3
    DATA_RANGE = 4
    DATA_LENGTH = 5
    DATA_LIMIT = 6
    ACCESS = 7


def is_alert(error: int) -> bool:
    """True when a status packet's ERR byte has the alert bit (a Hardware Error Status is set)."""
    return bool(error & ALERT)


def error_number(error: int) -> int:
    """The `ErrorCode` value (0 = none) of a status packet's ERR byte, without the alert bit."""
    return error & ~ALERT


def _crc_table() -> tuple[int, ...]:
    """CRC-16 with polynomial 0x8005, MSB first, no reflection, initial value 0."""
    table = []
    for byte in range(256):
        acc = byte << 8
        for _ in range(8):
            acc = ((acc << 1) ^ 0x8005) if acc & 0x8000 else acc << 1
        table.append(acc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()
_VECTOR_MIN = 200  # bytes from which the table of byte contributions beats the word loop (measured)
_VECTOR_MAX = INSTRUCTION_INDEX + MAX_LENGTH - CRC_SIZE  # bytes under the CRC of the longest packet


@functools.cache
def _word_table() -> tuple[int, ...]:
    """The CRC (from 0) of each two bytes w = b0 << 8 | b1: the loop's step, crc = table[crc ^ w].

    Sixteen bits shift a 16-bit CRC out whole, so two bytes at a time is one lookup. 64 k
    entries, built on first use (a few ms).
    """
    table = np.array(_CRC_TABLE, dtype=np.uint32)
    words = np.arange(1 << 16, dtype=np.uint32)
    first = table[words >> 8]
    return tuple((((first << 8) & 0xFFFF) ^ table[((first >> 8) ^ words) & 0xFF]).tolist())


@functools.cache
def _contributions() -> tuple[np.ndarray, np.ndarray]:
    """The CRC (from 0) of byte b followed by k zero bytes, flat at [256 k + b]; and 256 k, k descending.

    The CRC is linear over GF(2), so the CRC of a message is the XOR of its bytes'
    contributions: one fancy-index and one reduce instead of a Python loop. 512 kB, built
    on first use (a few ms).
    """
    table = np.array(_CRC_TABLE, dtype=np.uint16)
    rows = np.empty((_VECTOR_MAX, 256), dtype=np.uint16)
    rows[0] = table
    for k in range(1, _VECTOR_MAX):
        crc = rows[k - 1]
        rows[k] = (crc << 8) ^ table[crc >> 8]
    rows.setflags(write=False)
    starts = np.arange(_VECTOR_MAX - 1, -1, -1, dtype=np.intp) * 256
    return rows.ravel(), starts


def crc16(data: bytes | Sequence[int], crc: int = 0) -> int:
    """The Protocol 2.0 CRC of `data`, continuing from `crc` (0 for a fresh packet).

    Polynomial 0x8005, not reflected (dynamixel-sdk's ``updateCRC``). A loop over two bytes a
    step; from 200 bytes on, a fresh CRC is the XOR of table lookups in numpy instead.
    """
    size = len(data)
    data = bytes(data)
    if crc == 0 and _VECTOR_MIN <= size <= _VECTOR_MAX:
        flat, starts = _contributions()
        values = np.frombuffer(data, dtype=np.uint8)
        return int(np.bitwise_xor.reduce(flat[starts[_VECTOR_MAX - size:] + values]))
    even = size & ~1
    words = array.array("H", data[:even])
    if sys.byteorder == "little":
        words.byteswap()  # b0 << 8 | b1: the CRC reads the first byte first
    table = _word_table()
    for word in words:
        crc = table[crc ^ word]
    if even < size:
        crc = ((crc << 8) & 0xFFFF) ^ _CRC_TABLE[(crc >> 8) ^ data[-1]]
    return crc


def stuff(body: Body) -> Body:
    """Insert FD after each FF FF FD in `body` (INST..PARAM; the header precedes it on the wire).

    The header's own FF FF FD is not part of `body`, but a body starting FD after a header
    ending 00 cannot form the pattern, so only FF FF FD inside the body matters. Returns
    bytes, or a list of ints for a list (dynamixel-sdk's packets).
    """
    out = bytes(body).replace(_STUFFING_PATTERN, _STUFFED)
    return list(out) if isinstance(body, list) else out


def destuff(body: Body) -> Body:
    """Remove the FD added after each FF FF FD: the inverse of `stuff`, of the same kinds."""
    out = bytes(body).replace(_STUFFED, _STUFFING_PATTERN)
    return list(out) if isinstance(body, list) else out


def length_field(packet: bytes | Sequence[int]) -> int:
    """The LEN of a packet (INST, parameters and CRC, stuffed)."""
    return packet[LENGTH_INDEX] | packet[LENGTH_INDEX + 1] << 8


def _frame(packet_id: int, body: bytes) -> bytes:
    """Header, ID, LEN and CRC around an already stuffed (or deliberately unstuffed) body."""
    length = len(body) + CRC_SIZE
    head = HEADER + bytes([packet_id, length & 0xFF, length >> 8])
    crc = crc16(head + body)
    return head + body + bytes([crc & 0xFF, crc >> 8])


def instruction_packet(packet_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A complete, stuffed instruction packet."""
    if not (0 <= packet_id <= MAX_ID or packet_id == BROADCAST_ID):
        raise ValueError(f"packet id must be 0..{MAX_ID} or {BROADCAST_ID} (broadcast), got {packet_id}")
    return _frame(packet_id, stuff(bytes([instruction]) + bytes(params)))


def status_packet(packet_id: int, error: int, params: bytes = b"") -> bytes:
    """A complete, stuffed status packet (INST 0x55, ERR byte, parameters)."""
    return _frame(packet_id, stuff(bytes([STATUS, error]) + bytes(params)))


class FastReadPart(NamedTuple):
    """One device's part of a Fast Sync/Bulk Read reply."""

    id: int
    error: int
    data: bytes


def fast_read_length(data_lengths: Iterable[int]) -> int:
    """LEN of a Fast Sync/Bulk Read reply whose devices send these DATA lengths."""
    return 1 + sum(n + FAST_READ_OVERHEAD for n in data_lengths)  # INST, then each device's part


def fast_read_chunks(parts: Iterable[FastReadPart], length: int | None = None) -> list[bytes]:
    """The combined Fast Sync/Bulk Read status packet, as the piece each device sends.

    ID 0xFE, INST 0x55, then per device ERR, ID, DATA, CRC, where each device's CRC is the
    running CRC of the packet up to its data, so the last one is the packet's own CRC; the
    first piece carries the header. Not stuffed (e-manual). length: the LEN field (default:
    that of `parts`); a larger one announces devices that never send their part.
    """
    parts = list(parts)
    if length is None:
        length = fast_read_length(len(p.data) for p in parts)
    packet = bytearray(HEADER + bytes([BROADCAST_ID, length & 0xFF, length >> 8, STATUS]))
    chunks = []
    start = 0
    for part in parts:
        packet += bytes([part.error, part.id]) + part.data
        crc = crc16(packet)
        packet += bytes([crc & 0xFF, crc >> 8])
        chunks.append(bytes(packet[start:]))
        start = len(packet)
    return chunks


def fast_read_status(parts: Iterable[FastReadPart], length: int | None = None) -> bytes:
    """The whole Fast Sync/Bulk Read status packet (see `fast_read_chunks`)."""
    return b"".join(fast_read_chunks(parts, length))


class Packet(NamedTuple):
    """A received packet, de-stuffed: `params` excludes the ERR byte of status packets."""

    id: int
    instruction: int
    params: bytes
    error: int | None = None  # status packets only


class PacketReader:
    """Splits a byte stream into packets, as a servo does.

    Bytes before a header are dropped; a packet whose CRC does not match is ignored (as a
    servo ignores it) and counted in `crc_failures`. Feed bytes with `feed`, then iterate.
    """

    def __init__(self):
        self._buffer = bytearray()
        self.crc_failures = 0

    def feed(self, data: bytes) -> None:
        self._buffer += data

    @property
    def pending(self) -> int:
        """Bytes held back: the start of a packet not yet complete."""
        return len(self._buffer)

    def clear(self) -> None:
        """Drop held-back bytes (a servo's receive timeout)."""
        self._buffer.clear()

    def __iter__(self) -> Iterator[Packet]:
        while True:
            packet = self._next()
            if packet is None:
                return
            if packet is not False:
                yield packet

    def _next(self) -> Packet | None | bool:
        """The next packet; False for a skipped one; None when more bytes are needed."""
        buf = self._buffer
        start = buf.find(HEADER[:3])
        if start < 0:
            del buf[: max(0, len(buf) - 2)]  # keep a possible partial header
            return None
        del buf[:start]
        if len(buf) < INSTRUCTION_INDEX:
            return None
        length, packet_id = length_field(buf), buf[ID_INDEX]
        if buf[3] != HEADER[3] or packet_id in (0xFD, 0xFF) or not 3 <= length <= MAX_LENGTH:
            del buf[:1]  # not a real header: resynchronise one byte later
            return False
        total = INSTRUCTION_INDEX + length
        if len(buf) < total:
            return None
        raw = bytes(buf[:total])
        del buf[:total]
        if crc16(raw[:-CRC_SIZE]) != (raw[-2] | raw[-1] << 8):
            self.crc_failures += 1
            return False
        body = destuff(raw[INSTRUCTION_INDEX:-CRC_SIZE])
        if body[0] == STATUS and len(body) >= 2:
            return Packet(packet_id, body[0], body[2:], body[1])
        return Packet(packet_id, body[0], body[1:])


def parse_packets(data: bytes) -> list[Packet]:
    """Every valid packet in `data` (a convenience over `PacketReader`)."""
    reader = PacketReader()
    reader.feed(data)
    return list(reader)
