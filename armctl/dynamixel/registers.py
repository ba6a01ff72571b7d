"""One control-table item (`Register`), registers read or written together (`Block`), and what
some register values mean (`OperatingMode`, `StatusReturnLevel`, `HardwareErrorBit`).

Values are raw control-table units, little-endian on the wire (X-series e-manual, "Control
Table"). Which registers a model has, where, and their ranges: `armctl.dynamixel.table`.
"""

from __future__ import annotations

import enum
import functools
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

EEPROM_END = 64  # addresses below this are EEPROM (locked while Torque Enable is 1); a few above it too


class OperatingMode(enum.IntEnum):
    """Values of Operating_Mode (11); no other value is accepted. XL430/XC430 have no current modes (0, 5)."""

    CURRENT = 0
    VELOCITY = 1
    POSITION = 3  # Goal_Position within Min/Max_Position_Limit, one turn (the default)
    EXTENDED_POSITION = 4  # multi-turn
    CURRENT_BASED_POSITION = 5
    PWM = 16


class StatusReturnLevel(enum.IntEnum):
    """Values of Status_Return_Level (68): which instructions a servo answers."""

    PING = 0  # Ping only
    READ = 1  # Ping and Read
    ALL = 2  # every instruction (the default)


class HardwareErrorBit(enum.IntEnum):
    """Bits of Hardware_Error_Status (70); Shutdown (63) has the same bits."""

    INPUT_VOLTAGE = 0
    OVERHEATING = 2
    MOTOR_ENCODER = 3
    ELECTRICAL_SHOCK = 4
    OVERLOAD = 5

    @property
    def label(self) -> str:
        """The bit's name for people: "input voltage"."""
        return self.name.lower().replace("_", " ")


@dataclass(frozen=True)
class Register:
    """One control-table item."""

    name: str  # e-manual name with underscores: "Goal_Position"
    address: int
    size: int  # bytes: 1, 2 or 4
    area: str  # "EEPROM" (kept in flash, locked while Torque Enable is 1) | "RAM"
    access: str  # "R" | "RW"
    default: int  # factory value (raw units); 0 where the e-manual gives "-"
    low: int | None  # data range (raw); None = full range of the size
    high: int | None
    signed: bool = False
    choices: tuple[int, ...] | None = None  # the only values in [low, high] it takes (Operating Mode), if listed

    def __post_init__(self):
        if self.size not in (1, 2, 4):
            raise ValueError(f"register {self.name}: size must be 1, 2 or 4, got {self.size}")
        if self.area not in ("EEPROM", "RAM"):
            raise ValueError(f"register {self.name}: area must be 'EEPROM' or 'RAM', got {self.area!r}")
        if self.access not in ("R", "RW"):
            raise ValueError(f"register {self.name}: access must be 'R' or 'RW', got {self.access!r}")
        if self.area == "RAM" and self.address < EEPROM_END:
            raise ValueError(f"register {self.name}: address {self.address} is not in the RAM area")
        if self.choices is not None and not all(self.range[0] <= c <= self.range[1] for c in self.choices):
            raise ValueError(f"register {self.name}: choices {self.choices} are not all in its range {self.range}")
        lo, hi = self.representable
        if not lo <= self.default <= hi:
            raise ValueError(f"register {self.name}: default {self.default} does not fit {self.size} bytes")

    @property
    def representable(self) -> tuple[int, int]:
        """The values the register's size and signedness can hold."""
        bits = 8 * self.size
        return (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if self.signed else (0, (1 << bits) - 1)

    @property
    def range(self) -> tuple[int, int]:
        """The fixed data range (raw), the size's full range where the e-manual gives none."""
        lo, hi = self.representable
        return (lo if self.low is None else self.low, hi if self.high is None else self.high)

    def accepts(self, value: int) -> bool:
        """Whether a write of `value` is inside the fixed data range (else a Data Range error)."""
        lo, hi = self.range
        return lo <= value <= hi and (self.choices is None or value in self.choices)

    def decode(self, data: bytes) -> int:
        """Little-endian bytes -> value, sign-extended for signed registers."""
        return int.from_bytes(data[: self.size], "little", signed=self.signed)

    def encode(self, value: int) -> bytes:
        """Value -> little-endian bytes of the register's size (two's complement if signed)."""
        return int(value).to_bytes(self.size, "little", signed=self.signed)


@dataclass(frozen=True)
class Block:
    """Registers at consecutive addresses, read or written in one piece (one sync read's data)."""

    registers: tuple[Register, ...]

    def __post_init__(self):
        object.__setattr__(self, "registers", tuple(self.registers))
        if not self.registers:
            raise ValueError("a block needs at least one register")
        for before, after in zip(self.registers, self.registers[1:]):
            if after.address != before.address + before.size:
                raise ValueError(f"block: {after.name} (address {after.address}) does not follow "
                                 f"{before.name} (address {before.address}, size {before.size})")

    @property
    def address(self) -> int:
        return self.registers[0].address

    @property
    def size(self) -> int:
        """[bytes]"""
        return sum(r.size for r in self.registers)

    @functools.cached_property
    def dtype(self) -> np.dtype:
        """One block as a numpy record: little-endian fields named after the registers."""
        return np.dtype([(r.name, f"<{'i' if r.signed else 'u'}{r.size}") for r in self.registers])

    def decode(self, data) -> dict[str, int]:
        """One block's bytes -> each register's value, by name."""
        values, at = {}, 0
        for reg in self.registers:
            values[reg.name] = reg.decode(bytes(data[at: at + reg.size]))
            at += reg.size
        return values

    def unpack(self, data: bytes) -> list[np.ndarray]:
        """Blocks laid end to end (one per servo) -> each register's values, in block order."""
        rows = np.frombuffer(data, dtype=self.dtype)
        return [rows[name] for name in self._names]

    @functools.cached_property
    def _names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.registers)


HARDWARE_ERROR_BITS: Mapping[int, str] = MappingProxyType({bit.value: bit.label for bit in HardwareErrorBit})


def decode_hardware_error(status: int) -> tuple[str, ...]:
    """Hardware Error Status (70) value -> names of the set bits, lowest bit first."""
    return tuple(name for bit, name in HARDWARE_ERROR_BITS.items() if status >> bit & 1)
