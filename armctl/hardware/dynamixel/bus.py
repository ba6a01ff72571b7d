"""One serial port speaking Dynamixel Protocol 2.0 through the (patched) dynamixel-sdk.

`DynamixelBus` opens the port exclusively, retries transient communication failures
(counted in `BusStats`), and turns persistent ones into `HardwareError` naming the servo and
the SDK's result text with the likely fix. It knows registers (`armctl.dynamixel.table`)
but not joints: `DynamixelBackend` maps joints onto it and `armctl scan` pings through it.
"""

from __future__ import annotations

import logging
import os
import select
import termios
import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import serial
from dynamixel_sdk import GroupSyncWrite
from dynamixel_sdk.robotis_def import COMM_RX_CORRUPT, COMM_SUCCESS

from armctl.dynamixel.baud import check_baud_rate
from armctl.dynamixel.codec import ErrorCode, error_number, is_alert
from armctl.dynamixel.table import COMMON_REGISTERS, ServoModel
from armctl.dynamixel.registers import Block, Register
from armctl.errors import HardwareError, InputError, ServoError, SetupError
from armctl.hardware.dynamixel.messages import (
    describe_hardware_error,
    describe_open_error,
    describe_packet_error,
    describe_result,
)
from armctl.hardware.dynamixel.sdk_fixes import ExclusivePortHandler, PacketHandler, SyncReader

log = logging.getLogger(__name__)

FIRMWARE_VERSION = COMMON_REGISTERS["Firmware_Version"]  # read before the model is trusted
TORQUE_ENABLE = COMMON_REGISTERS["Torque_Enable"]
HARDWARE_ERROR_STATUS = COMMON_REGISTERS["Hardware_Error_Status"]
LATENCY_SYSFS = Path("/sys/bus/usb-serial/devices")
QUIET = 0.003  # [s] of silence that ends `drain`
DRAIN_MAX = 0.05  # [s] longest `drain`
# [s] how long `write_unanswered` waits for the status packet it does not take as an answer: the
# SDK's packet timeout is 34 ms at its default latency timer; room for a slow adapter or machine
UNANSWERED_REPLY = 0.1
PORT_FAILURES = (serial.SerialException, OSError, termios.error)  # the port itself failed (termios.error is no OSError)


@dataclass
class BusStats:
    """Counters for a run summary: transactions, retried attempts, failures by SDK result text."""

    transactions: int = 0  # attempts, successful or not
    retries: int = 0  # attempts repeated after a failure
    failures: Counter = field(default_factory=Counter)  # result text -> failed attempts

    def as_dict(self) -> dict:
        return {"transactions": self.transactions, "retries": self.retries, "failures": dict(self.failures)}


def latency_timer_path(port: str) -> Path | None:
    """The sysfs latency_timer file of a USB-serial adapter (``/dev/ttyUSB0``), None for others."""
    device = Path(os.path.realpath(port)).name
    path = LATENCY_SYSFS / device / "latency_timer"
    return path if path.is_file() else None


def check_latency_timer(port: str) -> int | None:
    """Read the adapter's latency timer [ms]; warn with the fix when it is above 1 ms.

    Returns None (quietly) where there is no such file: a pty, a CDC-ACM device, not Linux.
    """
    path = latency_timer_path(port)
    if path is None:
        return None
    try:
        value = int(path.read_text().strip())
    except (OSError, ValueError):
        return None
    if value > 1:
        log.warning(
            "%s: USB latency timer is %d ms, which caps the control loop at about %d Hz; "
            "set it to 1 ms with `echo 1 | sudo tee %s`, or for good with a udev rule: "
            'ACTION=="add", SUBSYSTEM=="usb-serial", DRIVER=="ftdi_sio", ATTR{latency_timer}="1"',
            port, value, 1000 // value, path)
    return value


class DynamixelBus:
    """A Protocol 2.0 bus on `port` at `baudrate` [bit/s]; `labels` names servos in messages (id -> joint).

    models: the servo models on the bus, whose Baud Rate tables `baudrate` must be in (None:
    any X-series model's).
    """

    def __init__(self, port: str, baudrate: int, *, retries: int = 3, labels: Mapping[int, str] | None = None,
                 models: Iterable[ServoModel] | None = None):
        if retries < 0:
            raise InputError(f"retries must be >= 0, got {retries}")
        self.port_name = port
        self.baudrate = baudrate
        self.retries = retries
        self.labels = dict(labels or {})
        self.models = None if models is None else tuple(models)
        self.stats = BusStats()
        self.handler = PacketHandler()
        self.port: ExclusivePortHandler | None = None

    # --- port ---------------------------------------------------------------------------
    def open(self) -> None:
        """Open the port; InputError for a baud rate the servos or the SDK lack, HardwareError if it fails."""
        check_baud_rate(self.baudrate, self.models)
        port = ExclusivePortHandler(self.port_name)
        port.baudrate = self.baudrate
        try:
            port.openPort()
        except PORT_FAILURES as e:
            raise SetupError(describe_open_error(self.port_name, e)) from e
        self.port = port

    def close(self) -> None:
        """Close the port; a port that already failed (unplugged) is closed as far as it goes."""
        if self.port is not None and self.port.is_open:
            try:
                self.port.closePort()
            except PORT_FAILURES as e:
                log.debug("closing %s: %s", self.port_name, e)
        self.port = None

    @property
    def is_open(self) -> bool:
        return self.port is not None and self.port.is_open

    def servo(self, servo_id: int) -> str:
        """"servo 3 (elbow_pitch)" for messages."""
        label = self.labels.get(servo_id)
        return f"servo {servo_id} ({label})" if label else f"servo {servo_id}"

    # --- transactions -------------------------------------------------------------------
    def transact(self, what: str, servo_id: int | None, call: Callable[[], tuple]):
        """Run `call() -> (value, result, error)` until it succeeds, at most 1 + retries times.

        Returns (value, error byte). A persistent failure raises HardwareError with the
        servo, what was attempted and the SDK's result text with the likely fix.
        """
        if not self.is_open:
            raise HardwareError(f"{what}: the bus on {self.port_name} is not open (connect first)")
        result = COMM_SUCCESS
        for attempt in range(self.retries + 1):
            if attempt:
                self.stats.retries += 1
            try:
                value, result, error = call()
            except PORT_FAILURES as e:
                self.port.is_using = False
                raise self._port_failed(what, e) from e
            except IndexError:  # the SDK indexes a reply too short for the request: a stale one
                self.port.is_using = False
                value, result, error = None, COMM_RX_CORRUPT, 0
            self.stats.transactions += 1
            if result == COMM_SUCCESS:
                return value, error
            self.stats.failures[self.handler.getTxRxResult(result)] += 1
            try:
                self.drain()
            except PORT_FAILURES as e:
                raise self._port_failed(what, e) from e
        who = self.servo(servo_id) if servo_id is not None else "bus"
        raise HardwareError(f"{who}: {what} failed {self.retries + 1} times: {describe_result(result)}")

    def _port_failed(self, what: str, error: BaseException) -> HardwareError:
        return HardwareError(f"{what}: the serial port failed: {error}; was the adapter unplugged or the bus "
                             "stopped?")

    def drain(self, reply_within: float = 0.0) -> None:
        """Discard bytes until the line has been quiet for `QUIET` s (at most `DRAIN_MAX` s), the
        quiet counted once a reply has begun when one is due within `reply_within` [s].

        After a timeout the late reply may still arrive; if it stayed in the buffer the next
        request would take it for its own answer (the SDK matches replies by id only).
        """
        ser = self.port.ser
        start = time.monotonic()
        while not ser.in_waiting and time.monotonic() - start < reply_within:  # the reply not begun yet
            select.select([ser.fileno()], [], [], QUIET / 4)
        start = quiet = time.monotonic()
        while (now := time.monotonic()) - quiet < QUIET and now - start < DRAIN_MAX:
            if ser.in_waiting:
                ser.reset_input_buffer()
                quiet = now
            else:
                select.select([ser.fileno()], [], [], QUIET / 4)

    def ping(self, servo_id: int) -> int:
        """The servo's Model Number; HardwareError when it does not answer."""
        model, _ = self.transact("ping", servo_id, lambda: self.handler.ping(self.port, servo_id))
        return model

    def read(self, servo_id: int, register: Register, *, raise_alerts: bool = True) -> int:
        """One register's value (sign-extended where the register is signed); a status packet's alert
        bit raises the servo's hardware error (ServoError) unless `raise_alerts` is False."""
        ph, port, address, size = self.handler, self.port, register.address, register.size

        def call():
            data, result, error = ph.readTxRx(port, servo_id, address, size)
            if result == COMM_SUCCESS and len(data) != size and not error_number(error):
                result = COMM_RX_CORRUPT  # a stale reply to an earlier request
            return data, result, error

        data, error = self.transact(f"reading {register.name}", servo_id, call)
        self.check_error(servo_id, error if raise_alerts else error_number(error), f"reading {register.name}")
        return register.decode(bytes(data))

    def write(self, servo_id: int, register: Register, value: int) -> None:
        """Write one register; an EEPROM register refused because torque is on gets torque off first."""
        data = list(register.encode(value))
        ph, port, address = self.handler, self.port, register.address

        def call():
            result, error = ph.writeTxRx(port, servo_id, address, register.size, data)
            return None, result, error

        what = f"writing {register.name} = {value}"
        _, error = self.transact(what, servo_id, call)
        if error_number(error) == ErrorCode.ACCESS and register.area == "EEPROM":
            log.warning("%s: %s refused while torque is on; turning torque off and writing again",
                        self.servo(servo_id), register.name)
            self.torque(servo_id, False)
            _, error = self.transact(what, servo_id, call)
        self.check_error(servo_id, error, what)

    def write_unanswered(self, servo_id: int, register: Register, value: int) -> None:
        """Write one register without waiting for its status packet, then drain the line.

        For ID (7) and Baud Rate (8): the reply, if the servo sends one, may carry the new id or
        leave at the old rate, where the SDK would not take it for the answer. Confirm by a ping
        at the new settings; an EEPROM register needs torque off first (it is locked while on)."""
        data = list(register.encode(value))
        what = f"writing {register.name} = {value}"
        self.transact(what, servo_id, lambda: (None, self.handler.writeTxOnly(self.port, servo_id, register.address,
                                                                               register.size, data), 0))
        try:
            self.drain(reply_within=UNANSWERED_REPLY)  # its status, if any, must not answer the next request
        except PORT_FAILURES as e:
            raise self._port_failed(what, e) from e

    def torque(self, servo_id: int, on: bool) -> None:
        def call():
            result, error = self.handler.write1ByteTxRx(self.port, servo_id, TORQUE_ENABLE.address, int(on))
            return None, result, error

        _, error = self.transact(f"torque {'on' if on else 'off'}", servo_id, call)
        if error_number(error):
            raise HardwareError(f"{self.servo(servo_id)}: torque {'on' if on else 'off'}: "
                                f"{describe_packet_error(error)}")
        if on and is_alert(error):
            self.raise_hardware_error(servo_id)

    def firmware(self, servo_id: int) -> int:
        def call():
            return self.handler.read1ByteTxRx(self.port, servo_id, FIRMWARE_VERSION.address)

        value, _ = self.transact("reading Firmware_Version", servo_id, call)
        return value

    def reboot(self, servo_id: int) -> None:
        """Reboot a servo (clears its Hardware Error Status; torque comes back off)."""
        def call():
            result, error = self.handler.reboot(self.port, servo_id)
            return None, result, error

        self.transact("reboot", servo_id, call)

    def broadcast_ping(self) -> dict[int, tuple[int, int]]:
        """Every servo that answers a broadcast ping: id -> (model number, firmware version).

        No answer at all is an empty dict, not an error (scan tries the next baud rate).
        """
        if not self.is_open:
            raise HardwareError(f"broadcast ping: the bus on {self.port_name} is not open")
        found, result = self.handler.broadcastPing(self.port)
        self.stats.transactions += 1
        if result != COMM_SUCCESS and not found:
            return {}
        return {servo_id: (int(model), int(firmware)) for servo_id, (model, firmware) in sorted(found.items())}

    # --- status and groups --------------------------------------------------------------
    def check_error(self, servo_id: int, error: int, what: str) -> None:
        """Raise for a status packet's error byte: ServoError for the alert bit, else HardwareError."""
        if error_number(error):
            raise HardwareError(f"{self.servo(servo_id)}: {what}: {describe_packet_error(error)}")
        if is_alert(error):
            self.raise_hardware_error(servo_id)

    def raise_hardware_error(self, servo_id: int, status: int | None = None) -> None:
        """Read Hardware_Error_Status (unless given) and raise ServoError with the named bits."""
        if status is None:
            status = self.hardware_error_status(servo_id)
        bits, message = describe_hardware_error(status)
        raise ServoError(f"{self.servo(servo_id)}: {message}", servo_id, bits)

    def hardware_error_status(self, servo_id: int) -> int:
        """Hardware_Error_Status (70) of a servo, raw (its status packet's alert bit is expected, not raised)."""
        return self.read(servo_id, HARDWARE_ERROR_STATUS, raise_alerts=False)

    def sync_reader(self, block: Block, ids: Iterable[int], fast: bool) -> SyncReader:
        """A (Fast) Sync Read of `block` from the servos `ids`."""
        return SyncReader(self.port, self.handler, block.address, block.size, list(ids), fast)

    def sync_writer(self, block: Block) -> GroupSyncWrite:
        """A Sync Write of `block`."""
        return GroupSyncWrite(self.port, self.handler, block.address, block.size)

    def sync_read(self, reader: SyncReader, what: str, *, raise_alerts: bool = True) -> None:
        """One sync read with retries; on persistent failure name the servo that is missing.

        A status packet's error raises (HardwareError); its alert bit raises the servo's named hardware
        error (ServoError) unless `raise_alerts` is False: then the caller reads `reader.errors` itself."""
        try:
            self.transact(what, None, lambda: (None, reader.read(), 0))
        except HardwareError as e:
            if isinstance(e.__cause__, PORT_FAILURES):  # the port itself is gone: no servo to blame
                raise
            missing = reader.failed_id if reader.failed_id is not None else self.find_silent(reader.data_dict)
            if missing is None:
                raise
            raise HardwareError(f"{self.servo(missing)} does not answer ({what}): {e}") from e
        if any(reader.errors.values()):
            for servo_id, error in reader.errors.items():
                self.check_error(servo_id, error if raise_alerts else error_number(error), what)

    def find_silent(self, ids: Iterable[int], tries: int = 2) -> int | None:
        """The first of `ids` that answers none of `tries` pings; None if all answer."""
        for servo_id in ids:
            for _ in range(tries):
                try:
                    _, result, _ = self.handler.ping(self.port, servo_id)
                except PORT_FAILURES as e:
                    self.port.is_using = False
                    raise self._port_failed("finding the servo that does not answer", e) from e
                if result == COMM_SUCCESS:
                    break
                self.drain()
            else:
                return servo_id
        return None
