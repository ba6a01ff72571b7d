"""dynamixel-sdk results and serial-port failures -> messages that say what to do next.

The SDK reports communication results as integers (``COMM_*``) with texts from
``getTxRxResult`` and status-packet errors as a byte (``getRxPacketError``); pyserial raises
``SerialException`` with an errno. These functions keep the SDK's own text (users search
for it) and add the likely cause and fix.
"""

from __future__ import annotations

import errno
import os

from dynamixel_sdk.protocol2_packet_handler import TXPACKET_MAX_LEN
from dynamixel_sdk.robotis_def import (
    COMM_NOT_AVAILABLE,
    COMM_PORT_BUSY,
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    COMM_TX_ERROR,
    COMM_TX_FAIL,
)

from armctl.dynamixel.codec import ErrorCode, error_number, is_alert
from armctl.dynamixel.registers import decode_hardware_error
from armctl.hardware.dynamixel.sdk_fixes import PacketHandler

_RESULT_HINTS = {
    COMM_RX_TIMEOUT: "no reply: check the baud rate (arm file bus.baudrate or --baud), the servo id and "
                     "that the servo speaks Protocol 2.0, its power and cable; "
                     "`armctl scan --port DEV` lists what answers",
    COMM_RX_CORRUPT: "a garbled reply: a baud-rate mismatch, noise or a loose cable; "
                     "`armctl scan --port DEV` lists what answers at which baud",
    COMM_PORT_BUSY: "the port is in use: another program or thread is talking on it; close it and retry",
    COMM_TX_FAIL: "could not write to the port: was the USB adapter unplugged?",
    COMM_TX_ERROR: f"the instruction packet is longer than the SDK allows ({TXPACKET_MAX_LEN} bytes): "
                   "fewer servos per packet",
    COMM_NOT_AVAILABLE: "the instruction is not available for this protocol or id",
}

_PACKET_ERROR_HINTS = {
    ErrorCode.RESULT_FAIL: "the servo could not process the instruction",
    ErrorCode.INSTRUCTION: "the servo does not know the instruction (an old firmware?)",
    ErrorCode.CRC: "the servo saw a CRC error: noise on the bus",
    ErrorCode.DATA_RANGE: "the value is outside the register's range",
    ErrorCode.DATA_LENGTH: "the data length does not match the register",
    ErrorCode.DATA_LIMIT: "the value is outside the servo's limit registers (position/velocity/current limits)",
    ErrorCode.ACCESS: "the register cannot be accessed: read-only, or an EEPROM register while torque is on",
}

_HANDLER = PacketHandler()


def describe_result(result: int) -> str:
    """SDK communication result -> "<SDK text> (<likely cause and fix>)"."""
    text = _HANDLER.getTxRxResult(result) or f"[TxRxResult] unknown result {result}"
    hint = _RESULT_HINTS.get(result)
    return f"{text} ({hint})" if hint else text


def describe_packet_error(error: int) -> str:
    """Status packet error byte -> "<SDK text> (<what it means>)", alert bit included."""
    parts = []
    number = error_number(error)
    if number:
        text = _HANDLER.getRxPacketError(number)
        hint = _PACKET_ERROR_HINTS.get(number)
        parts.append(f"{text} ({hint})" if hint else text)
    if is_alert(error):
        parts.append("alert bit set: the servo has a hardware error")
    return "; ".join(parts) if parts else "no error"


def describe_hardware_error(status: int) -> tuple[tuple[str, ...], str]:
    """Hardware Error Status value -> (bit names, message with the fix)."""
    bits = decode_hardware_error(status)
    names = ", ".join(bits) if bits else f"unknown bits 0x{status:02X}"
    fix = ("the servo turned its torque off; remove the cause (load, heat, supply voltage), "
           "then reboot it (`armctl reboot`) or power-cycle it")
    return bits, f"hardware error: {names}; {fix}"


def port_holders(port: str) -> list[str]:
    """The processes holding the exclusive lock on `port` (as pyserial and dynamixel-sdk take it),
    as "pid 1234 (armctl)", where /proc/locks tells (Linux); [] elsewhere."""
    try:
        info = os.stat(port)
        device = f"{os.major(info.st_dev):02x}:{os.minor(info.st_dev):02x}:{info.st_ino}"
        with open("/proc/locks") as locks:
            pids = [fields[4] for fields in map(str.split, locks) if len(fields) > 5 and fields[5] == device]
    except OSError:
        return []
    found = []
    for pid in pids:
        try:
            with open(f"/proc/{pid}/comm") as comm:
                found.append(f"pid {pid} ({comm.read().strip()})")
        except OSError:  # gone, or not ours to look at
            found.append(f"pid {pid}")
    return found


def describe_open_error(port: str, exc: BaseException) -> str:
    """Why `port` could not be opened, with the fix (permissions, another program, a wrong path)."""
    code = getattr(exc, "errno", None)
    text = str(exc)
    if code == errno.EACCES or "Permission denied" in text:
        return (f"cannot open {port}: permission denied; add your user to the dialout group "
                "(`sudo usermod -aG dialout $USER`, then log in again) or install a udev rule "
                "that gives the adapter mode 0666")
    if code in (errno.EAGAIN, errno.EBUSY) or "exclusively lock" in text:
        holders = port_holders(port)
        who = f" ({', '.join(holders)})" if holders else " (another armctl, Dynamixel Wizard, a serial monitor)"
        return f"cannot open {port}: the port is in use by another program{who}; close it and retry"
    if code == errno.ENOENT or "No such file" in text:
        return (f"cannot open {port}: no such device; is the adapter plugged in? "
                "(`ls /dev/ttyUSB* /dev/ttyACM*` lists serial adapters)")
    return f"cannot open {port}: {text}"
