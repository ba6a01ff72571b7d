"""The dynamixel-sdk 4.1.0 work-arounds, byte for byte on a pseudo-terminal pair.

The SDK (patched and unpatched) talks to the slave side of a pty opened here; the test reads
the master side and answers with status packets written out literally. Expected bytes are the
e-manual's published examples (emanual.robotis.com/docs/en/dxl/protocol2/, "Instruction
Details"), or, for stuffed packets, bytes spelled out by hand with the CRC computed by the
unpatched SDK's own ``updateCRC``.
"""

from __future__ import annotations

import os
import select
import signal
import threading
import tty

import pytest
import serial
from dynamixel_sdk import GroupSyncRead, GroupSyncWrite, PortHandler, Protocol2PacketHandler
from dynamixel_sdk.robotis_def import COMM_PORT_BUSY, COMM_RX_TIMEOUT, COMM_SUCCESS
from hypothesis import given
from hypothesis import strategies as st

from armctl.dynamixel.codec import crc16, stuff
from armctl.dynamixel.codec import destuff as unstuff
from armctl.hardware.dynamixel.sdk_fixes import ExclusivePortHandler, PacketHandler

pytestmark = pytest.mark.usefixtures("patient_sdk")  # see conftest: a loaded machine is slow

SDK = Protocol2PacketHandler()  # the unpatched reference


def h(text: str) -> bytes:
    return bytes.fromhex(text)


def with_crc(packet_hex: str) -> bytes:
    """Append the CRC the unpatched SDK computes (an implementation independent of ours)."""
    body = list(h(packet_hex))
    crc = SDK.updateCRC(0, body, len(body))
    return bytes(body + [crc & 0xFF, crc >> 8])


class PtyBus:
    """A pty pair: the SDK opens `name`; the test reads and writes `master`."""

    def __init__(self):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.name = os.ttyname(self.slave)
        self.received = b""

    def answer(self, request_length: int, reply: bytes = b"") -> threading.Thread:
        """In a thread: read `request_length` bytes, then write `reply`."""

        def serve():
            data = b""
            while len(data) < request_length:
                ready, _, _ = select.select([self.master], [], [], 2.0)
                if not ready:
                    break
                data += os.read(self.master, 4096)
            self.received = data
            if reply:
                os.write(self.master, reply)

        thread = threading.Thread(target=serve, daemon=True)
        thread.start()
        return thread

    def drain(self) -> bytes:
        data = b""
        while select.select([self.master], [], [], 0.05)[0]:
            data += os.read(self.master, 4096)
        return data

    def close(self):
        os.close(self.master)
        os.close(self.slave)


@pytest.fixture
def bus():
    pty_bus = PtyBus()
    yield pty_bus
    pty_bus.close()


def open_port(name: str, cls=ExclusivePortHandler):
    port = cls(name)
    assert port.openPort()
    return port


def exchange(bus, port, request: bytes, reply: bytes, call):
    thread = bus.answer(len(request), reply)
    result = call()
    thread.join(3.0)
    assert bus.received == request
    return result


# --- the e-manual's examples ---------------------------------------------------------------

PING = h("FF FF FD 00 01 03 00 01 19 4E")
PING_STATUS = h("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D")
READ = h("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15")
READ_STATUS = h("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0")
WRITE = h("FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89")
WRITE_STATUS = h("FF FF FD 00 01 04 00 55 00 A1 0C")
SYNC_READ = h("FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA")
SYNC_READ_STATUS = h("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0"
                     "FF FF FD 00 02 08 00 55 00 1F 08 00 00 BA BE")
SYNC_WRITE = h("FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87")


@pytest.mark.parametrize("handler", [PacketHandler(), SDK], ids=["patched", "sdk"])
def test_ping_read_write_match_the_emanual_examples(bus, handler):
    port = open_port(bus.name)
    model, result, error = exchange(bus, port, PING, PING_STATUS, lambda: handler.ping(port, 1))
    assert (model, result, error) == (1030, COMM_SUCCESS, 0)
    value, result, error = exchange(bus, port, READ, READ_STATUS,
                                    lambda: handler.read4ByteTxRx(port, 1, 132))
    assert (value, result, error) == (166, COMM_SUCCESS, 0)
    result, error = exchange(bus, port, WRITE, WRITE_STATUS,
                             lambda: handler.write4ByteTxRx(port, 1, 116, 512))
    assert (result, error) == (COMM_SUCCESS, 0)
    port.closePort()


@pytest.mark.parametrize("handler", [PacketHandler(), SDK], ids=["patched", "sdk"])
def test_sync_read_and_sync_write_match_the_emanual_examples(bus, handler):
    port = open_port(bus.name)
    group = GroupSyncRead(port, handler, 132, 4)
    assert group.addParam(1) and group.addParam(2)
    assert exchange(bus, port, SYNC_READ, SYNC_READ_STATUS, group.txRxPacket) == COMM_SUCCESS
    assert [group.getData(i, 132, 4) for i in (1, 2)] == [166, 2079]

    writer = GroupSyncWrite(port, handler, 116, 4)
    writer.addParam(1, list((150).to_bytes(4, "little")))
    writer.addParam(2, list((170).to_bytes(4, "little")))
    assert exchange(bus, port, SYNC_WRITE, b"", writer.txPacket) == COMM_SUCCESS
    port.closePort()


# --- CRC and stuffing ----------------------------------------------------------------------

@given(st.binary(max_size=1100))  # both the loop (< 48 bytes, > 1024) and the table of contributions
def test_crc16_equals_the_sdk_crc(data):
    assert crc16(data) == SDK.updateCRC(0, list(data), len(data))
    assert PacketHandler().updateCRC(0, list(data), len(data)) == crc16(data)


def test_crc16_of_the_emanual_examples():
    for packet in (PING, READ, WRITE, SYNC_READ, SYNC_WRITE, READ_STATUS):
        crc = crc16(packet[:-2])
        assert bytes([crc & 0xFF, crc >> 8]) == packet[-2:]


# bodies rich in FF and FD, where stuffing happens
_stuffy = st.lists(st.sampled_from([0x00, 0xFF, 0xFD, 0x55]), max_size=60)


@given(_stuffy)
def test_unstuff_inverts_stuff_and_stuffed_bodies_hold_no_header(body):
    stuffed = stuff(body)
    assert unstuff(stuffed) == body
    for i in range(len(stuffed) - 2):
        if stuffed[i:i + 3] == [0xFF, 0xFF, 0xFD]:
            assert stuffed[i + 3:i + 4] == [0xFD]


def _packet(body: list[int]) -> list[int]:
    length = len(body) + 2
    return [0xFF, 0xFF, 0xFD, 0x00, 0x01, length & 0xFF, length >> 8, *body, 0, 0]


@given(_stuffy)
def test_handler_stuffing_round_trips(body):
    handler = PacketHandler()
    packet = [0x55, 0x00, *body]
    stuffed = handler.addStuffing(_packet(packet))
    assert stuffed[7:-2] == stuff(packet)
    assert handler.removeStuffing(stuffed)[7:-2] == packet


def test_defect4_sdk_remove_stuffing_eats_a_later_unstuffed_ff_fd_fd():
    # body: FF FF FD (stuffed: + FD), then 00 FF FD FD, which is plain data (no FF FF before)
    body = [0x55, 0x00, 0xFF, 0xFF, 0xFD, 0x00, 0xFF, 0xFD, 0xFD]
    stuffed = PacketHandler().addStuffing(_packet(body))
    assert stuffed[7:-2] == [0x55, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0x00, 0xFF, 0xFD, 0xFD]
    sdk_out = SDK.removeStuffing(list(stuffed))
    sdk_length = sdk_out[5] | sdk_out[6] << 8
    assert sdk_out[7:7 + sdk_length - 2] != body  # the SDK drops the last FD too
    assert PacketHandler().removeStuffing(stuffed)[7:-2] == body


# --- defect 1: stuffing of outgoing packets ------------------------------------------------

HOMING_OFFSET = 20
MINUS_131073 = (-131073) & 0xFFFFFFFF  # bytes FF FF FD FF
# Write Homing_Offset = -131073 to id 1, stuffed: FF FF FD in the data gets one more FD,
# LEN counts it (0x0A instead of 0x09) and the CRC covers the stuffed packet.
WRITE_HOMING = with_crc("FF FF FD 00 01 0A 00 03 14 00 FF FF FD FD FF")
READ_HOMING = with_crc("FF FF FD 00 01 07 00 02 14 00 04 00")
READ_HOMING_STATUS = with_crc("FF FF FD 00 01 09 00 55 00 FF FF FD FD FF")


def test_defect1_sdk_sends_the_packet_unstuffed(bus):
    port = open_port(bus.name, PortHandler)
    SDK.write4ByteTxOnly(port, 1, HOMING_OFFSET, MINUS_131073)
    sent = bus.drain()
    assert sent == with_crc("FF FF FD 00 01 09 00 03 14 00 FF FF FD FF")  # no stuffing
    port.closePort()


def test_defect1_patched_write_is_stuffed_and_reads_back(bus):
    port = open_port(bus.name)
    handler = PacketHandler()
    result, error = exchange(bus, port, WRITE_HOMING, WRITE_STATUS,
                             lambda: handler.write4ByteTxRx(port, 1, HOMING_OFFSET, MINUS_131073))
    assert (result, error) == (COMM_SUCCESS, 0)
    value, result, error = exchange(bus, port, READ_HOMING, READ_HOMING_STATUS,
                                    lambda: handler.read4ByteTxRx(port, 1, HOMING_OFFSET))
    assert (result, error) == (COMM_SUCCESS, 0)
    assert value == MINUS_131073
    port.closePort()


# --- defect 2: fast sync read replies are never de-stuffed ---------------------------------

FAST_SYNC_READ = with_crc("FF FF FD 00 FE 09 00 8A 84 00 04 00 01 02")
# One status packet, id 0xFE: per servo ERR ID DATA(4) CRC(2); the last CRC is the packet's.
# Servo 1's Present_Position is 0xFFFDFFFF (FF FF FD FF; stuffed: FF FF FD FD FF), servo 2's
# 2079. The inner CRC bytes (12 34) are not checked by a receiver.
FAST_STUFFED = with_crc("FF FF FD 00 FE 12 00 55  00 01 FF FF FD FD FF 12 34  00 02 1F 08 00 00")
# The same reply sent unstuffed, as some devices (and the project's emulator) do; and one whose
# data holds FF FF FD FD (0xFDFDFFFF) unstuffed, which de-stuffing would wrongly shorten.
FAST_UNSTUFFED = with_crc("FF FF FD 00 FE 11 00 55  00 01 FF FF FD FF 12 34  00 02 1F 08 00 00")
FAST_UNSTUFFED_FD_FD = with_crc("FF FF FD 00 FE 11 00 55  00 01 FF FF FD FD 12 34  00 02 1F 08 00 00")
FF_FF_FD_FD = 0xFDFDFFFF


@pytest.mark.parametrize("reply, first", [
    (FAST_STUFFED, MINUS_131073), (FAST_UNSTUFFED, MINUS_131073), (FAST_UNSTUFFED_FD_FD, FF_FF_FD_FD),
], ids=["stuffed", "unstuffed", "unstuffed-fd-fd"])
def test_defect2_patched_fast_sync_read_decodes_stuffed_and_unstuffed_replies(bus, reply, first):
    port = open_port(bus.name)
    group = GroupSyncRead(port, PacketHandler(), 132, 4)
    group.addParam(1)
    group.addParam(2)
    assert exchange(bus, port, FAST_SYNC_READ, reply, group.fastSyncRead) == COMM_SUCCESS
    assert [group.getData(i, 132, 4) for i in (1, 2)] == [first, 2079]
    port.closePort()


def test_defect2_sdk_misreads_a_stuffed_fast_sync_read_reply(bus):
    port = open_port(bus.name, PortHandler)
    group = GroupSyncRead(port, SDK, 132, 4)
    group.addParam(1)
    group.addParam(2)
    result = exchange(bus, port, FAST_SYNC_READ, FAST_STUFFED, group.fastSyncRead)
    assert result != COMM_SUCCESS or [group.getData(i, 132, 4) for i in (1, 2)] != [MINUS_131073, 2079]
    port.closePort()


# --- defect 3: the port stays "in use" after an interrupted receive -------------------------

PING_7 = 10  # bytes in a ping of id 7


def _interrupted_ping(bus, port, handler):
    """Ping a silent id and interrupt it (a signal, as Ctrl-C is) while the SDK waits for the reply.

    The signal is sent once the bus has the whole request, so it always lands between the
    request and the reply timeout (a fixed timer could fire before the SDK began, under load).
    """

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    def interrupt_once_sent():
        data = b""
        while len(data) < PING_7 and select.select([bus.master], [], [], 2.0)[0]:
            data += os.read(bus.master, 4096)
        os.kill(os.getpid(), signal.SIGALRM)

    previous = signal.signal(signal.SIGALRM, interrupt)
    watcher = threading.Thread(target=interrupt_once_sent, daemon=True)
    try:
        watcher.start()
        with pytest.raises(KeyboardInterrupt):
            handler.ping(port, 7)  # nobody answers: the SDK polls until its reply timeout
    finally:
        watcher.join(3.0)
        signal.signal(signal.SIGALRM, previous)


@pytest.mark.parametrize("handler, after", [(PacketHandler(), COMM_RX_TIMEOUT), (SDK, COMM_PORT_BUSY)],
                         ids=["patched", "sdk"])
def test_defect3_interrupted_receive_leaves_the_port_usable(bus, handler, after):
    port = open_port(bus.name)
    _interrupted_ping(bus, port, handler)
    _, result, _ = handler.ping(port, 7)
    assert result == after
    port.closePort()


def test_exclusive_port_refuses_a_second_opener(bus):
    first = open_port(bus.name)
    with pytest.raises(serial.SerialException, match="Could not exclusively lock port"):
        ExclusivePortHandler(bus.name).openPort()
    first.closePort()
    second = open_port(bus.name)  # free again after close
    second.closePort()


def test_where_no_descriptor_can_be_waited_on_the_port_polls_as_the_sdk_does(bus, monkeypatch):
    """The fallback the non-POSIX platforms take (pyserial's own read and write), run here on a pty."""
    from armctl.hardware.dynamixel import sdk_fixes

    monkeypatch.setattr(sdk_fixes, "POSIX", False)
    port = open_port(bus.name)
    assert port.ser.exclusive is None  # no lock asked where pyserial has none
    model, result, error = exchange(bus, port, PING, PING_STATUS, lambda: PacketHandler().ping(port, 1))
    assert (model, result, error) == (1030, COMM_SUCCESS, 0)
    port.closePort()
