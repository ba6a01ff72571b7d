"""The baud rates a bus may use: the e-manual's Baud Rate table, each model's range, the SDK's list.

References: the X-series e-manual pages, "Baud Rate (8)" (https://emanual.robotis.com/docs/
en/dxl/x/xm430-w350/#baud-rate8, the same table on every X-series page; XL330 pages stop at
value 6, 4 Mbps), and the installed dynamixel-sdk's own `PortHandler.getCFlagBaud`.
"""

import pytest
from dynamixel_sdk import PortHandler

from armctl.dynamixel import baud
from armctl.dynamixel.baud import BAUD_RATE_VALUES, SDK_BAUD_RATES, baud_rates, check_baud_rate, model_baud_rates
from armctl.dynamixel.table import MODELS_BY_NAME
from armctl.errors import InputError

EMANUAL_BAUD_RATE = {0: 9600, 1: 57600, 2: 115200, 3: 1000000, 4: 2000000, 5: 3000000, 6: 4000000, 7: 4500000}
BELOW_4M = (9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000)
# Rates people try: the usual UART ones and every rate the SDK or the e-manual names.
CANDIDATES = sorted({300, 1200, 2400, 4800, 14400, 31250, 74880, 128000, 250000, 256000, 1500000,
                     4500000, 6000000, 10500000, *SDK_BAUD_RATES, *EMANUAL_BAUD_RATE.values()})


@pytest.mark.parametrize("rate", CANDIDATES)
def test_canary_sdk_baud_rates_are_what_the_installed_sdk_opens(rate):
    """Fails the day dynamixel-sdk opens another rate (4.5 Mbps, say): then update SDK_BAUD_RATES."""
    opens = PortHandler("/dev/null").getCFlagBaud(rate) > 0
    assert opens == (rate in SDK_BAUD_RATES)


def test_baud_rate_values_are_the_emanual_table():
    assert dict(BAUD_RATE_VALUES) == EMANUAL_BAUD_RATE


@pytest.mark.parametrize("model", sorted(MODELS_BY_NAME))
def test_each_model_has_the_rates_of_its_emanual_page(model):
    top = 4000000 if model.startswith("XL330") else 4500000
    assert model_baud_rates(MODELS_BY_NAME[model]) == tuple(r for r in EMANUAL_BAUD_RATE.values() if r <= top)


def test_a_bus_runs_at_the_rates_its_servos_and_the_sdk_share():
    assert baud_rates() == BELOW_4M  # 4.5 Mbps: in the register's table, but the SDK cannot open it
    assert baud_rates([MODELS_BY_NAME["XM430-W350"], MODELS_BY_NAME["XL330-M288"]]) == BELOW_4M


def test_a_model_narrows_the_rates_once_the_sdk_opens_them_all(monkeypatch):
    monkeypatch.setattr(baud, "SDK_BAUD_RATES", SDK_BAUD_RATES | {4500000})
    assert baud_rates() == (*BELOW_4M, 4500000)
    assert baud_rates([MODELS_BY_NAME["XM430-W350"]]) == (*BELOW_4M, 4500000)
    assert baud_rates([MODELS_BY_NAME["XM430-W350"], MODELS_BY_NAME["XL330-M077"]]) == BELOW_4M


def test_check_baud_rate_lists_the_valid_rates():
    check_baud_rate(1000000)
    with pytest.raises(InputError, match=r"^baud rate 4500000 is not one the Dynamixel SDK supports and a "
                                         r"Dynamixel X-series servo can be set to; use one of 9600, 57600, "
                                         r"115200, 1000000, 2000000, 3000000, 4000000$"):
        check_baud_rate(4500000)
    with pytest.raises(InputError, match=r"^baud rate 19200 is not one .* and XL330-M288, XM430-W350 can be set"):
        check_baud_rate(19200, [MODELS_BY_NAME["XM430-W350"], MODELS_BY_NAME["XL330-M288"]])
