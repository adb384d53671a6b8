"""epid.units: one display unit and one precision per quantity (issue 22, part 5)."""

import pytest

from epid.units import (
    display_unit,
    fmt,
    fmt_error,
    fmt_interval,
    fmt_step,
    quantity_of,
    show,
    show_many,
    to_display,
)


@pytest.mark.parametrize(
    "value, text",
    [
        (35.232, "35.23"),  # 4 significant digits (was 35.232: five at >= 1)
        (598.06, "598.1"),
        (0.009831, "0.009831"),
        (0.2200001, "0.22"),  # no trailing zeros
        (65536.0, "65536"),  # fixed point below 1e6, not 6.554e+04
        (4.8e7, "4.8e+07"),
        (3.845e-5, "3.845e-05"),
        (0.0, "0"),
        (float("nan"), "nan"),
    ],
)
def test_fmt(value, text):
    assert fmt(value) == text


def test_a_standard_error_has_two_digits():
    assert fmt_error(0.0005481) == "0.00055" and fmt_error(0.2078) == "0.21"


@pytest.mark.parametrize(
    "value, lo, hi, shown",
    [
        # the bad example K_p 0.22 [0.22, 0.2201]: the width 1.6e-4 shown with 2
        # digits needs 5 decimals
        (0.22, 0.21992, 0.22008, ("0.22000", "0.21992", "0.22008")),
        # width 12.1 N: no decimal for the width, one for the value's 3 digits
        (24.499, 16.448, 28.58, ("24.5", "16.4", "28.6")),
        (9.831, 9.054, 10.61, ("9.83", "9.05", "10.61")),  # theta in ms
        # the value's 3 digits may ask one decimal more than the width's, not four more
        (-0.0003232, -0.01689, 0.01625, ("-0.0003", "-0.0169", "0.0163")),
        (0.1501, 0.1491, 0.1512, ("0.1501", "0.1491", "0.1512")),
    ],
)
def test_an_interval_is_shown_at_the_precision_of_its_width(value, lo, hi, shown):
    assert fmt_interval(value, lo, hi) == shown
    v, a, b = (float(x) for x in shown)
    assert a < b  # the width shows: its ends differ


def test_a_quantised_value_is_shown_to_its_step():
    count = 1e3 / (20.0 * 204.8)  # one ADC count, 0.2441 mm at K_m 20 V/m, K_AD 204.8/V
    assert fmt_step(304 * count, count) == "74.22"  # was 74.2188 (4 decimals of 0.244 mm)
    assert fmt_step(30.4 * count, count) == "7.42" and fmt_step(0.0, count) == "0.00"
    assert fmt_step(1.5, 2.0) == "1.5"  # a 2-unit step: one decimal


def test_theta_has_its_own_unit_and_every_other_quantity_its_si_units():
    assert to_display(0.009831, "s", "theta") == pytest.approx((9.831, "ms"))
    assert to_display(0.15, "s", "T_p") == (0.15, "s")
    assert to_display(0.15, "s") == (0.15, "s")
    assert display_unit("s", "theta") == "ms" and display_unit("Pa/V") == "MPa/V"
    assert show(0.009831, "s", "theta") == "9.831 ms" and show(1.767e-4, "m^2") == "176.7 mm^2"
    assert show(0.00244, "V/count") == "2.44 mV/count"
    assert show_many((1.0957, 3.1788), "V", " .. ") == "1.096 .. 3.179 V"
    assert show_many((35.2316, 24.5035), "N") == "35.23 / 24.5 N"


@pytest.mark.parametrize(
    "label, q",
    [("theta", "theta"), ("pressure.theta", "theta"), ("theta (valve dead time)", "theta"),
     ("T_p, pressure time constant (Eq. 8)", "T_p"), ("", "")],
)  # fmt: skip
def test_quantity_of(label, q):
    assert quantity_of(label) == q
