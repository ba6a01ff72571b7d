"""The baud rates a Dynamixel bus can run at: what its servos can be set to and the SDK can open.

A servo's Baud Rate register (8) picks its bit rate from `BAUD_RATE_VALUES` (X-series
e-manual, "Baud Rate (8)"); its model's range of that register says which ones it has
(XL330: 0..6, up to 4 Mbps; the other X-series models: 0..7, up to 4.5 Mbps). The driver
opens the port through dynamixel-sdk, whose PortHandler knows a fixed list of rates
(`SDK_BAUD_RATES`, pinned against the installed SDK by a test): 4.5 Mbps is not among them.
Every check of a baud rate (arm files, `armctl scan`, `armctl run --baud`, the bus) asks
`baud_rates`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from types import MappingProxyType

from armctl.dynamixel.table import MODELS_BY_NUMBER, ServoModel
from armctl.errors import InputError

# Baud Rate (8) value -> [bit/s], the same on every X-series model
BAUD_RATE_VALUES: Mapping[int, int] = MappingProxyType({
    0: 9_600, 1: 57_600, 2: 115_200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000, 6: 4_000_000, 7: 4_500_000,
})

# [bit/s] the rates dynamixel-sdk 4.1.0's PortHandler can open (its getCFlagBaud list); for
# any other, setBaudRate fails
SDK_BAUD_RATES = frozenset({
    9_600, 19_200, 38_400, 57_600, 115_200, 230_400, 460_800, 500_000, 576_000, 921_600,
    1_000_000, 1_152_000, 2_000_000, 2_500_000, 3_000_000, 3_500_000, 4_000_000,
})


def baud_rate_value(baudrate: int) -> int:
    """The Baud Rate (8) register value that selects `baudrate` [bit/s]; InputError if none does."""
    for value, rate in BAUD_RATE_VALUES.items():
        if rate == baudrate:
            return value
    raise InputError(f"no Dynamixel Baud Rate (8) value selects {baudrate} bit/s; the register's rates are "
                     f"{', '.join(map(str, BAUD_RATE_VALUES.values()))}")


def model_baud_rates(model: ServoModel) -> tuple[int, ...]:
    """[bit/s] the rates `model`'s Baud Rate register can select, ascending."""
    low, high = model.register("Baud_Rate").range
    return tuple(sorted(rate for value, rate in BAUD_RATE_VALUES.items() if low <= value <= high))


def baud_rates(models: Iterable[ServoModel] | None = None) -> tuple[int, ...]:
    """[bit/s] the rates a bus of `models` can run at, ascending.

    A rate every one of `models` can be set to (without models: that some X-series model can
    be set to) and that dynamixel-sdk can open.
    """
    if models is None:
        usable = set().union(*(model_baud_rates(m) for m in MODELS_BY_NUMBER.values()))
    else:
        usable = set(BAUD_RATE_VALUES.values()).intersection(*(model_baud_rates(m) for m in models))
    return tuple(sorted(usable & SDK_BAUD_RATES))


def check_baud_rate(baudrate: int, models: Iterable[ServoModel] | None = None) -> None:
    """InputError listing `baud_rates(models)` unless `baudrate` [bit/s] is one of them."""
    models = None if models is None else tuple(models)
    rates = baud_rates(models)
    if baudrate not in rates:
        servos = "a Dynamixel X-series servo" if models is None else ", ".join(sorted({m.name for m in models}))
        raise InputError(f"baud rate {baudrate} is not one the Dynamixel SDK supports and {servos} can be "
                         f"set to; use one of {', '.join(map(str, rates))}")
