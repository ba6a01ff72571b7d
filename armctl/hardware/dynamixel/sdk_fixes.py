"""Work-arounds for defects of dynamixel-sdk 4.1.0 (Protocol 2.0), as subclasses of its classes.

Each defect was confirmed by reading the installed SDK source
(``dynamixel_sdk/protocol2_packet_handler.py``, ``port_handler.py``) and has a test in
``tests/hardware/test_sdk_fixes.py`` that fails against the unpatched class:

1. ``Protocol2PacketHandler.txPacket`` calls ``addStuffing(txpacket)`` and drops its result.
   ``addStuffing`` builds a new list when the length grows, so an instruction whose data holds
   ``FF FF FD`` (Homing_Offset -131073, extended-position goals) goes out unstuffed. A receiver
   that follows the e-manual removes the FD after every FF FF FD, so unstuffed data holding
   ``FF FF FD FD`` arrives one byte short, and one that resynchronises on headers loses the
   packet. (The project's emulator reads by length and accepts either.)
2. ``rxPacket(port, fast_option=True)`` (Fast Sync Read / Fast Bulk Read replies) never removes
   byte stuffing, so a stuffed reply whose bytes hold ``FF FF FD`` is read with an extra ``FD``
   and every later servo's block is shifted. Devices differ here (the e-manual's packet rules
   stuff every packet; the project's emulator, like some firmware, sends fast replies
   unstuffed), so the fix de-stuffs exactly when the reply's length says it was stuffed: a
   Fast Sync Read reply of n blocks of d bytes has LEN = 1 + n (d + 4) once unstuffed.
3. ``txPacket`` / ``rxPacket`` set ``port.is_using`` and clear it only on their normal return
   paths: an exception inside them (Ctrl-C while waiting for a reply, a serial error) leaves
   the port marked busy and every later call answers ``COMM_PORT_BUSY`` ("Port is in use!"),
   so not even torque-off on exit goes through (DynamixelSDK issue #247).
4. ``removeStuffing`` compacts the packet in place but looks back at bytes it has already
   overwritten: after one de-stuffing it also removes the ``FD`` of a later ``xx FF FD FD``
   whose first byte is not ``FF`` (valid, unstuffed data).

Beyond the defects: `ExclusivePortHandler` opens the port exclusively and waits for bytes in
select() instead of spinning (the SDK polls a ``timeout=0`` port in a loop that holds the
GIL), and the CRC and the stuffing are the project's codec (`armctl.dynamixel.codec`): the
same CRC-16 as the SDK's ``updateCRC``, which rebuilds its 256-entry table on every call.
"""

from __future__ import annotations

import os
import select

import serial
from dynamixel_sdk import GroupSyncRead, PortHandler, Protocol2PacketHandler
from dynamixel_sdk.protocol2_packet_handler import TXPACKET_MAX_LEN
from dynamixel_sdk.robotis_def import (
    BROADCAST_ID,
    COMM_PORT_BUSY,
    COMM_RX_CORRUPT,
    COMM_SUCCESS,
    COMM_TX_ERROR,
    COMM_TX_FAIL,
)

from armctl.dynamixel.codec import (
    CRC_SIZE,
    ERROR_INDEX,
    FAST_READ_OVERHEAD,
    HEADER,
    ID_INDEX,
    INSTRUCTION_INDEX,
    LENGTH_INDEX,
    crc16,
    destuff,
    length_field,
    stuff,
)

POSIX = os.name == "posix"  # a serial port is a file descriptor select() can wait on
POLL_WAIT = 0.0005  # [s] longest wait for a byte in one readPort call


def _with_body(packet: list[int], body: list[int], crc: list[int]) -> list[int]:
    """`packet`'s header and ID, then LEN for `body`, `body` and `crc` (the SDK's list form)."""
    length = len(body) + CRC_SIZE
    return [*packet[:LENGTH_INDEX], length & 0xFF, length >> 8, *body, *crc]


class PacketHandler(Protocol2PacketHandler):
    """`Protocol2PacketHandler` with defects 1-4 fixed; otherwise the SDK's code paths."""

    def updateCRC(self, crc_accum, data_blk_ptr, data_blk_size):  # noqa: N802 (SDK name)
        return crc16(data_blk_ptr[:data_blk_size], crc_accum)

    def addStuffing(self, packet):  # noqa: N802
        end = INSTRUCTION_INDEX + length_field(packet) - CRC_SIZE
        body = packet[INSTRUCTION_INDEX:end]
        stuffed = stuff(body)
        return packet if len(stuffed) == len(body) else _with_body(packet, stuffed, [0] * CRC_SIZE)

    def removeStuffing(self, packet):  # noqa: N802
        end = INSTRUCTION_INDEX + length_field(packet) - CRC_SIZE
        body = packet[INSTRUCTION_INDEX:end]
        plain = destuff(body)
        return packet if len(plain) == len(body) else _with_body(packet, plain, packet[end:end + CRC_SIZE])

    def txPacket(self, port, txpacket):  # noqa: N802
        """Stuff, frame, CRC and send `txpacket` (edited in place: callers read it afterwards)."""
        if port.is_using:
            return COMM_PORT_BUSY
        port.is_using = True
        try:
            txpacket[:] = self.addStuffing(txpacket)  # defect 1: keep the stuffed packet
            total = INSTRUCTION_INDEX + length_field(txpacket)
            if total > TXPACKET_MAX_LEN:
                port.is_using = False
                return COMM_TX_ERROR
            txpacket[:len(HEADER)] = HEADER
            crc = crc16(txpacket[:total - CRC_SIZE])
            txpacket[total - 2], txpacket[total - 1] = crc & 0xFF, crc >> 8
            port.clearPort()
            if port.writePort(txpacket[:total]) != total:
                port.is_using = False
                return COMM_TX_FAIL
            return COMM_SUCCESS
        except BaseException:
            port.is_using = False  # defect 3
            raise

    def rxPacket(self, port, fast_option):  # noqa: N802
        try:
            return super().rxPacket(port, fast_option)
        except BaseException:
            port.is_using = False  # defect 3
            raise

    def fastSyncReadRx(self, port, dxl_id, length):  # noqa: N802
        """The blocks (ERR ID DATA CRC per servo, `length` bytes) of a Fast Sync Read reply."""
        rxpacket, result = self.rxPacket(port, True)
        if result != COMM_SUCCESS or rxpacket[ID_INDEX] != dxl_id:
            return [], result, 0
        if length_field(rxpacket) != 1 + length:  # INST and the blocks, unstuffed
            rxpacket = self.removeStuffing(rxpacket)  # defect 2: a stuffed reply
        return rxpacket[ERROR_INDEX:ERROR_INDEX + length], result, rxpacket[ERROR_INDEX]

    def broadcastPing(self, port):  # noqa: N802
        try:
            return super().broadcastPing(port)
        except BaseException:
            port.is_using = False  # defect 3
            raise


class SyncReader(GroupSyncRead):
    """`GroupSyncRead` of one block from fixed ids that keeps what the SDK's group drops.

    After `read()`: `data_dict[id]` the block's bytes, `errors[id]` each servo's status error
    byte (its alert bit, `codec.ALERT`: a hardware error), `failed_id` the servo whose reply was missing
    (plain sync read only; a fast sync read reply is one packet for all servos).
    ``fast`` picks Fast Sync Read (0x8A, one status packet) or Sync Read (0x82, one per servo).
    """

    def __init__(self, port, ph, start_address: int, data_length: int, ids, fast: bool):
        super().__init__(port, ph, start_address, data_length)
        for dxl_id in ids:
            self.addParam(dxl_id)
        self.fast = fast
        self.errors: dict[int, int] = {}
        self.failed_id: int | None = None

    def read(self) -> int:
        """One sync read transaction; returns the SDK result code."""
        return self.fastSyncRead() if self.fast else self.txRxPacket()

    def rxPacket(self):  # noqa: N802
        self.last_result = False
        self.failed_id = None
        for dxl_id in self.data_dict:
            data, result, error = self.ph.readRx(self.port, dxl_id, self.data_length)
            if result != COMM_SUCCESS:
                self.failed_id = dxl_id
                return result
            self.data_dict[dxl_id] = data
            self.errors[dxl_id] = error
        self.last_result = True
        return COMM_SUCCESS

    def fastSyncReadRxPacket(self):  # noqa: N802
        self.last_result = False
        self.failed_id = None
        block = self.data_length + FAST_READ_OVERHEAD  # ERR, ID, DATA, CRC (codec.fast_read_chunks)
        count = len(self.data_dict)
        raw, result, _ = self.ph.fastSyncReadRx(self.port, BROADCAST_ID, block * count)
        if result != COMM_SUCCESS:
            return result
        if len(raw) < block * count:
            return COMM_RX_CORRUPT
        for start in range(0, block * count, block):
            dxl_id = raw[start + 1]
            if dxl_id not in self.data_dict:
                return COMM_RX_CORRUPT
            self.data_dict[dxl_id] = raw[start + 2:start + 2 + self.data_length]
            self.errors[dxl_id] = raw[start]
        self.last_result = True
        return COMM_SUCCESS


class ExclusivePortHandler(PortHandler):
    """`PortHandler` that opens the serial port exclusively (pyserial ``exclusive=True``: flock).

    A second process opening the same port gets ``serial.SerialException`` from `openPort`
    instead of interleaving its packets with ours. The port is opened with ``timeout=0`` as
    the SDK expects (it polls). On POSIX systems reads wait in select() on the port's file
    descriptor; elsewhere (Windows: no descriptor to wait on, and no exclusive lock) pyserial
    and the SDK's own polling are used.
    """

    def setupPort(self, cflag_baud):  # noqa: N802
        if self.is_open:
            self.closePort()
        self.ser = serial.Serial(port=self.port_name, baudrate=self.baudrate,
                                 bytesize=serial.EIGHTBITS, timeout=0, exclusive=True if POSIX else None)
        self.is_open = True
        self.ser.reset_input_buffer()
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True

    def readPort(self, length):  # noqa: N802
        """Up to `length` bytes; when none are there, wait for one for at most `POLL_WAIT` s.

        The SDK calls this in a loop until its packet timeout: through pyserial with
        ``timeout=0`` that loop spins on the CPU holding the GIL, starving other threads (an
        in-process virtual bus). This reads the non-blocking descriptor directly and waits in
        select(), without the GIL, returning as soon as a byte arrives.
        """
        if length <= 0:
            return b""
        if not POSIX:
            return super().readPort(length)
        fd = self.ser.fd
        for wait in (0.0, POLL_WAIT):  # a tty in raw mode with VMIN 0 reads b"" when empty
            if wait and not select.select([fd], [], [], wait)[0]:
                break
            try:
                data = os.read(fd, length)
            except BlockingIOError:
                continue
            if data:
                return data
        return b""

    def writePort(self, packet):  # noqa: N802
        """Write the whole packet to the descriptor (pyserial's write adds a select per call)."""
        data = bytes(packet)
        if not POSIX:
            return self.ser.write(data)
        fd, written = self.ser.fd, 0
        while written < len(data):
            try:
                written += os.write(fd, data[written:])
            except BlockingIOError:
                select.select([], [fd], [], POLL_WAIT)
        return written

    def closePort(self):  # noqa: N802
        if self.ser is not None:
            self.ser.close()
        self.is_open = False
        self.is_using = False
