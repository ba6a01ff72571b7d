"""The virtual Protocol 2.0 bus behind `armctl emulate`: servos on a pseudo-terminal.

Owns one emulated servo's control table and its rules (`servo`), what the servos do with
each instruction packet (`instructions`) and the bus that serves them from a pty, backed by
any `armctl.hardware.Backend` (`bus`). Imports `armctl.errors`, `armctl.config`,
`armctl.dynamixel` and `armctl.hardware` (the backends whose joints the servos are).
"""

from armctl.emulator.bus import ErrorInjection, Faults, ServoRemoval, VirtualBus

__all__ = ["VirtualBus", "Faults", "ServoRemoval", "ErrorInjection"]
