"""The bit rate of the serial line a pseudo-terminal carries: what its client set with termios.

A pty moves bytes without timing them, but it keeps the termios settings its client made:
pyserial and dynamixel-sdk set the output and input speed of the port they open. The virtual
bus reads that speed each time bytes arrive and lets a servo hear them only when it equals the
servo's Baud Rate (8), as a UART at another bit rate decodes nothing but noise.
"""

from __future__ import annotations

import termios
from collections.abc import Mapping
from types import MappingProxyType

# termios speed code (B9600, B1000000, ...) -> [bit/s], every one this platform defines
_SPEEDS: Mapping[int, int] = MappingProxyType({
    getattr(termios, name): int(name[1:]) for name in dir(termios) if name[:1] == "B" and name[1:].isdigit()
})


def line_speed(fd: int) -> int | None:
    """[bit/s] the speed the client of the pty `fd` (either side) set; None if unknown or B0.

    A rate set through Linux's BOTHER (4.5 Mbit/s: no B constant) is unknown here, as it is to
    dynamixel-sdk, which cannot open it either.
    """
    try:
        speed = termios.tcgetattr(fd)[5]  # ospeed: the rate the client transmits at
    except termios.error:
        return None
    return _SPEEDS.get(speed) or None
