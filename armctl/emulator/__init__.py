"""The virtual Protocol 2.0 bus behind `armctl emulate`: servos on a pseudo-terminal.

Owns one emulated servo's control table and its rules (`servo`), what the servos do with
each instruction packet (`instructions`), the faults it can rehearse (`faults`), the server
that answers on a pty, backed by any `armctl.hardware.Backend` (`server`), and `VirtualBus`,
that server in a process of its own with its Python API kept here (`bus`). Imports
`armctl.errors`, `armctl.config`, `armctl.dynamixel` and `armctl.hardware` (the backends whose
joints the servos are).
"""

from armctl.emulator.bus import VirtualBus
from armctl.emulator.faults import ErrorInjection, Faults, ServoRemoval
from armctl.emulator.server import BusServer

__all__ = ["VirtualBus", "BusServer", "Faults", "ServoRemoval", "ErrorInjection"]
