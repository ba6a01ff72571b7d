"""What the servos on a virtual bus do with each Protocol 2.0 instruction packet.

Replies follow the e-manual (https://emanual.robotis.com/docs/en/dxl/protocol2/): no status
packet for broadcast Read/Write, Sync/Bulk Write, Action, Factory Reset, Reboot or Clear; a
broadcast Factory Reset with option 0xFF is not executed ("Factory Reset (0x06)": from firmware
42 the X-series ignore it), with 0x01 or 0x02 it is; Clear of the turn count is refused with
Result Fail while Moving (122) is 1; Reboot and Factory Reset happen after their status packet
(which carries the old ID, at the old baud rate). Ping always answered, Read
answered from Status Return Level 1, everything else at level 2; broadcast Ping, Sync Read
and Bulk Read answered by each servo in turn (ids in order for Ping, the packet's order
otherwise), each after its Return Delay Time; Fast Sync/Bulk Read answered as one combined,
unstuffed status packet, built part by part by the servos in the packet's order (a missing
servo, or one whose firmware predates these instructions, cuts it short: the servos after it
wait for its part). Unknown instructions get an Instruction error.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from armctl.dynamixel.codec import (
    BROADCAST_ID, ErrorCode, FastReadPart, Instruction, Packet, fast_read_chunks, fast_read_length, status_packet,
)
from armctl.dynamixel.registers import StatusReturnLevel

if TYPE_CHECKING:
    from armctl.emulator.server import BusServer
    from armctl.emulator.servo import VirtualServo


FACTORY_RESET_ALL = 0xFF  # the option that resets the ID too: ignored when broadcast (X-series FW 42+)
CLEAR_MULTI_TURN = b"\x01\x44\x58\x4c\x22"  # Clear's parameters: 0x01 (turn count), then "DXL" 0x22


_READS_PRESENT = frozenset({Instruction.READ, Instruction.SYNC_READ, Instruction.BULK_READ,
                            Instruction.FAST_SYNC_READ, Instruction.FAST_BULK_READ, Instruction.CLEAR})


def _reset_option(params: bytes) -> int:
    return params[0] if params else FACTORY_RESET_ALL


def _word(data: bytes, at: int) -> int:
    return data[at] | data[at + 1] << 8


class InstructionHandler:
    """Executes instruction packets on a `BusServer`'s servos and sends the replies."""

    def __init__(self, bus: BusServer):
        self.bus = bus
        self._single = {
            Instruction.PING: self._ping,
            Instruction.READ: self._read,
            Instruction.WRITE: self._write,
            Instruction.REG_WRITE: self._reg_write,
            Instruction.ACTION: self._action,
            Instruction.FACTORY_RESET: self._factory_reset,
            Instruction.REBOOT: self._reboot,
            Instruction.CLEAR: self._clear,
        }
        # run after the status packet, as a real servo does: it answers with its old ID and baud rate
        self._after_reply = {
            Instruction.REBOOT: lambda servo, params: servo.reboot(),
            Instruction.FACTORY_RESET: lambda servo, params: servo.factory_reset(_reset_option(params)),
        }
        self._group = {
            Instruction.SYNC_READ: self._sync_read,
            Instruction.FAST_SYNC_READ: self._fast_sync_read,
            Instruction.SYNC_WRITE: self._sync_write,
            Instruction.BULK_READ: self._bulk_read,
            Instruction.FAST_BULK_READ: self._fast_bulk_read,
            Instruction.BULK_WRITE: self._bulk_write,
        }

    @staticmethod
    def needs_present(packet: Packet) -> bool:
        """Whether answering `packet` reads the present registers (they must be fresh)."""
        return packet.error is None and packet.instruction in _READS_PRESENT

    def handle(self, packet: Packet, baudrate: int | None) -> None:
        """Execute `packet`, sent at `baudrate` [bit/s]: only servos at that Baud Rate hear it."""
        if packet.error is not None:
            return  # a status packet (another device's, or our own echo): servos ignore it
        try:
            name = Instruction(packet.instruction).name
        except ValueError:
            name = f"UNKNOWN_0x{packet.instruction:02X}"
        self.bus.count(name)
        servos = self.bus.answering(baudrate)
        self.bus.heard(packet.id, servos)
        if packet.instruction in self._group:
            if packet.id == BROADCAST_ID:
                self._group[packet.instruction](servos, packet.params)
            return
        targets = servos if packet.id == BROADCAST_ID else [s for s in servos if s.id == packet.id]
        action = self._single.get(packet.instruction)
        for servo in targets:
            if action is None:
                error, level = ErrorCode.INSTRUCTION, StatusReturnLevel.ALL
                params = b""
            else:
                error, params, level = action(servo, packet.params, packet.id == BROADCAST_ID)
            if level is not None and servo.status_return_level >= level:
                self._reply(servo, error, params)
            if not error and packet.instruction in self._after_reply:
                self._after_reply[packet.instruction](servo, packet.params)

    def _reply(self, servo: VirtualServo, error: int, params: bytes = b"") -> None:
        self.bus.send(servo.return_delay, status_packet(servo.id, error | servo.alert, params))

    # --- single-servo instructions: return (error, params, reply level or None) -------
    def _ping(self, servo, params, broadcast):
        return ErrorCode.NONE, servo.raw("Model_Number") + servo.raw("Firmware_Version"), StatusReturnLevel.PING

    def _read(self, servo, params, broadcast):
        if broadcast:
            return ErrorCode.NONE, b"", None
        if len(params) != 4:
            return ErrorCode.DATA_LENGTH, b"", StatusReturnLevel.READ
        error, data = servo.read(_word(params, 0), _word(params, 2))
        return error, data, StatusReturnLevel.READ

    def _write(self, servo, params, broadcast):
        error = servo.write(_word(params, 0), params[2:]) if len(params) > 2 else ErrorCode.DATA_LENGTH
        self._after_write(servo)
        return error, b"", None if broadcast else StatusReturnLevel.ALL

    def _reg_write(self, servo, params, broadcast):
        error = servo.reg_write(_word(params, 0), params[2:]) if len(params) > 2 else ErrorCode.DATA_LENGTH
        return error, b"", None if broadcast else StatusReturnLevel.ALL

    def _action(self, servo, params, broadcast):
        error = servo.action()
        self._after_write(servo)
        return error, b"", None if broadcast else StatusReturnLevel.ALL

    def _factory_reset(self, servo, params, broadcast):
        """Checked here, executed after the reply (`_after_reply`)."""
        option = _reset_option(params)
        if broadcast and option == FACTORY_RESET_ALL:
            return ErrorCode.RESULT_FAIL, b"", None  # not executed (every servo would become ID 1); no reply
        return servo.check_factory_reset(option), b"", None if broadcast else StatusReturnLevel.ALL

    def _reboot(self, servo, params, broadcast):
        return ErrorCode.NONE, b"", None if broadcast else StatusReturnLevel.ALL

    def _clear(self, servo, params, broadcast):
        if params != CLEAR_MULTI_TURN:
            return ErrorCode.DATA_RANGE, b"", None if broadcast else StatusReturnLevel.ALL
        return servo.clear_multi_turn(), b"", None if broadcast else StatusReturnLevel.ALL

    def _after_write(self, servo: VirtualServo) -> None:
        self.bus.goals_changed()

    # --- group instructions (broadcast id only) ---------------------------------------
    def _sync_requests(self, servos, params):
        """(servo, address, length) per listed id that is on the bus, in the packet's order."""
        if len(params) < 5:
            return []
        address, length = _word(params, 0), _word(params, 2)
        by_id = {s.id: s for s in servos}
        return [(by_id.get(i), address, length) for i in params[4:]]

    def _bulk_requests(self, servos, params):
        by_id = {s.id: s for s in servos}
        return [(by_id.get(params[i]), _word(params, i + 1), _word(params, i + 3))
                for i in range(0, len(params) - 4, 5)]

    def _each_reads(self, requests) -> None:
        for servo, address, length in requests:
            if servo is not None and servo.status_return_level >= StatusReturnLevel.READ:
                error, data = servo.read(address, length)
                self._reply(servo, error, data)

    def _fast_reads(self, requests) -> None:
        """One status packet, sent part by part; cut short at the first servo not on the bus."""
        length = fast_read_length(n for _, _, n in requests)
        parts, delays = [], []
        for servo, address, n in requests:
            if servo is None or not servo.fast_read:
                break  # missing, or its firmware ignores the instruction
            error, data = servo.read(address, n)
            parts.append(FastReadPart(servo.id, error | servo.alert, data if not error else bytes(n)))
            delays.append(servo.return_delay)
        for delay, chunk in zip(delays, fast_read_chunks(parts, length)):
            self.bus.send(delay, chunk)

    def _sync_read(self, servos, params):
        self._each_reads(self._sync_requests(servos, params))

    def _fast_sync_read(self, servos, params):
        self._fast_reads(self._sync_requests(servos, params))

    def _bulk_read(self, servos, params):
        self._each_reads(self._bulk_requests(servos, params))

    def _fast_bulk_read(self, servos, params):
        self._fast_reads(self._bulk_requests(servos, params))

    def _sync_write(self, servos, params):
        if len(params) < 4:
            return
        address, length = _word(params, 0), _word(params, 2)
        by_id = {s.id: s for s in servos}
        for i in range(4, len(params) - length, length + 1):
            servo = by_id.get(params[i])
            if servo is not None:
                servo.write(address, params[i + 1: i + 1 + length])
        self.bus.goals_changed()

    def _bulk_write(self, servos, params):
        by_id = {s.id: s for s in servos}
        i = 0
        while i + 5 <= len(params):
            servo_id, address, length = params[i], _word(params, i + 1), _word(params, i + 3)
            servo = by_id.get(servo_id)
            if servo is not None:
                servo.write(address, params[i + 5: i + 5 + length])
            i += 5 + length
        self.bus.goals_changed()
