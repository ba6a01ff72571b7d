"""What can go wrong on a virtual bus, to rehearse it: lost and corrupted replies, latency,
servos that leave the bus, hardware error bits that rise. Times on the bus clock [s].
"""

from __future__ import annotations

from dataclasses import dataclass

from armctl.dynamixel.registers import HARDWARE_ERROR_BITS


@dataclass(frozen=True)
class ServoRemoval:
    """Servo `servo_id` stops answering at bus time `at` [s]."""

    servo_id: int
    at: float = 0.0


@dataclass(frozen=True)
class ErrorInjection:
    """Hardware Error Status bit `bit` rises on servo `servo_id` at bus time `at` [s]."""

    servo_id: int
    bit: int
    at: float = 0.0

    def __post_init__(self):
        if self.bit not in HARDWARE_ERROR_BITS:
            raise ValueError(f"hardware error bit must be one of {sorted(HARDWARE_ERROR_BITS)} "
                             f"({', '.join(HARDWARE_ERROR_BITS.values())}), got {self.bit}")


@dataclass(frozen=True)
class Faults:
    """What goes wrong on the bus. Probabilities per status packet; times on the bus clock [s]."""

    drop: float = 0.0  # fraction of replies never sent
    corrupt: float = 0.0  # fraction of replies with one byte flipped
    latency: float = 0.0  # [s] added before every reply
    removals: tuple[ServoRemoval, ...] = ()
    errors: tuple[ErrorInjection, ...] = ()
    seed: int = 0

    def __post_init__(self):
        for name in ("drop", "corrupt"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be a fraction in [0, 1], got {value}")
        if self.latency < 0:
            raise ValueError(f"latency must be >= 0 s, got {self.latency}")
        object.__setattr__(self, "removals", tuple(self.removals))
        object.__setattr__(self, "errors", tuple(self.errors))
