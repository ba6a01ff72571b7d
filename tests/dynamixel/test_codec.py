"""The Protocol 2.0 codec against the e-manual's published packets and independent references.

Example packets: https://emanual.robotis.com/docs/en/dxl/protocol2/ (Ping, Read, Write,
Sync Read/Write, Bulk Read/Write, Fast Sync Read); CRC page: /docs/en/dxl/crc/.
"""

import pytest
from dynamixel_sdk import Protocol2PacketHandler
from hypothesis import given, settings
from hypothesis import strategies as st

from armctl.dynamixel.codec import (
    BROADCAST_ID, FastReadPart, Instruction, Packet, PacketReader, crc16, destuff, fast_read_chunks,
    fast_read_status, instruction_packet, parse_packets, status_packet, stuff,
)


def h(text: str) -> bytes:
    return bytes.fromhex(text)


# (id, instruction, params, the e-manual's bytes)
EMANUAL_INSTRUCTIONS = [
    (1, Instruction.PING, "", "FFFFFD00 01 0300 01 194E"),
    (BROADCAST_ID, Instruction.PING, "", "FFFFFD00 FE 0300 01 3142"),
    (1, Instruction.READ, "8400 0400", "FFFFFD00 01 0700 02 8400 0400 1D15"),
    (1, Instruction.WRITE, "7400 00020000", "FFFFFD00 01 0900 03 7400 00020000 CA89"),
    (BROADCAST_ID, Instruction.SYNC_READ, "8400 0400 01 02", "FFFFFD00 FE 0900 82 8400 0400 0102 CEFA"),
    (BROADCAST_ID, Instruction.SYNC_WRITE, "7400 0400 01 96000000 02 AA000000",
     "FFFFFD00 FE 1100 83 7400 0400 01 96000000 02 AA000000 8287"),
    (BROADCAST_ID, Instruction.BULK_READ, "01 9000 0200 02 9200 0100",
     "FFFFFD00 FE 0D00 92 01 9000 0200 02 9200 0100 1A05"),
    (BROADCAST_ID, Instruction.BULK_WRITE, "01 2000 0200 A000 02 1F00 0100 50",
     "FFFFFD00 FE 1000 93 01 2000 0200 A000 02 1F00 0100 50 B768"),
    (BROADCAST_ID, Instruction.FAST_SYNC_READ, "8400 0400 03 07 04", "FFFFFD00 FE 0A00 8A 8400 0400 030704 20F2"),
]

# (id, error, params, the e-manual's bytes)
EMANUAL_STATUS = [
    (1, 0, "060426", "FFFFFD00 01 0700 55 00 060426 655D"),
    (2, 0, "060426", "FFFFFD00 02 0700 55 00 060426 6F6D"),
    (1, 0, "A6000000", "FFFFFD00 01 0800 55 00 A6000000 8CC0"),
    (2, 0, "1F080000", "FFFFFD00 02 0800 55 00 1F080000 BABE"),
    (1, 0, "7700", "FFFFFD00 01 0600 55 00 7700 C369"),
    (2, 0, "24", "FFFFFD00 02 0500 55 00 24 8BA9"),
]


@pytest.mark.parametrize("packet_id, instruction, params, expected", EMANUAL_INSTRUCTIONS)
def test_instruction_packets_match_the_emanual(packet_id, instruction, params, expected):
    assert instruction_packet(packet_id, instruction, h(params)) == h(expected)


@pytest.mark.parametrize("packet_id, error, params, expected", EMANUAL_STATUS)
def test_status_packets_match_the_emanual(packet_id, error, params, expected):
    assert status_packet(packet_id, error, h(params)) == h(expected)


@pytest.mark.parametrize("expected", [e[-1] for e in EMANUAL_INSTRUCTIONS + EMANUAL_STATUS])
def test_crc_of_emanual_packets(expected):
    raw = h(expected)
    assert crc16(raw[:-2]) == raw[-2] | raw[-1] << 8


def test_fast_sync_read_reply_matches_the_emanual():
    # e-manual: ID3 166, ID7 2079, ID4 1023 (XC330-T288, Present Position); one status packet
    parts = [FastReadPart(3, 0, h("A6000000")), FastReadPart(7, 0, h("1F080000")),
             FastReadPart(4, 0, h("FF030000"))]
    expected = h("FFFFFD00 FE 1900 55 00 03 A6000000 8408 00 07 1F080000 16CA 00 04 FF030000 D19E")
    assert fast_read_status(parts) == expected
    chunks = fast_read_chunks(parts)
    assert [len(c) for c in chunks] == [16, 8, 8] and b"".join(chunks) == expected


def test_fast_read_status_with_missing_devices_announces_them_all():
    short = fast_read_status([FastReadPart(1, 0, b"\x00\x08")], length=1 + 2 * (2 + 4))
    assert short[5:7] == bytes([13, 0]) and len(short) == 8 + 2 + 4  # LEN says 2 devices, 1 came


def test_stuffing_example_and_stuffed_length_and_crc():
    assert stuff(h("FFFFFD")) == h("FFFFFDFD")
    assert stuff(h("FFFD")) == h("FFFD")
    assert destuff(h("FFFFFDFD")) == h("FFFFFD")
    packet = instruction_packet(1, Instruction.WRITE, h("7400 FFFFFD00"))
    assert packet == h("FFFFFD00 01 0A00 03 7400 FFFFFDFD00") + packet[-2:]  # LEN counts the added FD
    assert crc16(packet[:-2]) == packet[-2] | packet[-1] << 8  # CRC over the stuffed bytes
    assert parse_packets(packet) == [Packet(1, Instruction.WRITE, h("7400 FFFFFD00"))]


def test_reader_skips_noise_and_bad_crc_and_reassembles_split_packets():
    good = status_packet(5, 0x80 | 6, h("0102"))
    bad = bytearray(instruction_packet(1, Instruction.PING))
    bad[-1] ^= 0xFF
    reader = PacketReader()
    stream = b"\x00\xff\x12" + bytes(bad) + good + instruction_packet(2, Instruction.PING)
    got = []
    for byte in stream:  # one byte at a time, as a serial port may deliver them
        reader.feed(bytes([byte]))
        got.extend(reader)
    assert got == [Packet(5, 0x55, h("0102"), 0x86), Packet(2, Instruction.PING, b"")]
    assert reader.crc_failures == 1 and reader.pending == 0


def test_instruction_packet_refuses_a_reserved_id():
    with pytest.raises(ValueError, match=r"packet id must be 0..252 or 254 \(broadcast\), got 253"):
        instruction_packet(0xFD, Instruction.PING)


# Bodies rich in FF and FD so that the stuffing pattern is common.
_bodies = st.lists(st.sampled_from([0x00, 0xFD, 0xFF, 0x55, 0x01]), max_size=40).map(bytes)


@settings(max_examples=300, deadline=None)
@given(_bodies)
def test_destuff_inverts_stuff(body):
    stuffed = stuff(body)
    assert destuff(stuffed) == body
    # no FF FF FD is left without its stuffing FD
    for i in range(len(stuffed) - 2):
        if stuffed[i: i + 3] == b"\xff\xff\xfd":
            assert stuffed[i + 3: i + 4] == b"\xfd"


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 252), st.sampled_from(list(Instruction)), _bodies, st.binary(max_size=8))
def test_packets_round_trip_through_the_reader(packet_id, instruction, params, noise):
    noise = noise.replace(b"\xff", b"")  # noise without a header start
    stream = noise + instruction_packet(packet_id, instruction, params) + status_packet(packet_id, 7, params)
    assert parse_packets(stream) == [Packet(packet_id, instruction, params), Packet(packet_id, 0x55, params, 7)]


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=64))
def test_crc_agrees_with_the_sdk(data):
    assert crc16(data) == Protocol2PacketHandler().updateCRC(0, list(data), len(data))


@pytest.mark.parametrize("servos", [1, 7, 8, 100, 203])  # 17 .. 1027 bytes under the CRC: loop, tables
def test_crc_of_long_sync_writes_agrees_with_the_sdk(servos):
    # The e-manual's Sync Write (Goal Position 116, 4 bytes) extended to `servos` servos.
    params = h("7400 0400") + b"".join(bytes([i % 253]) + (150 + i).to_bytes(4, "little") for i in range(servos))
    packet = instruction_packet(BROADCAST_ID, Instruction.SYNC_WRITE, params)
    expected = Protocol2PacketHandler().updateCRC(0, list(packet[:-2]), len(packet) - 2)
    assert crc16(packet[:-2]) == crc16(list(packet[:-2])) == expected == packet[-2] | packet[-1] << 8
    assert crc16(packet[9:-2], crc16(packet[:9])) == expected  # the loop, continuing from a piece


def test_stuffing_keeps_the_sdk_list_form():
    body = list(h("55 00 FFFFFD 00 FFFD FD"))
    assert stuff(body) == list(h("55 00 FFFFFDFD 00 FFFD FD")) and destuff(stuff(body)) == body
    assert stuff(bytes(body)) == bytes(stuff(body))


def test_crc_continues_across_pieces():
    data = h("FFFFFD00 01 0700 55 00 060426")
    assert crc16(data[7:], crc16(data[:7])) == crc16(data)
