"""ATD against its data-sheet transfer function: 10 and 8 bits, VRL/VRH, clipping, the channel map, the
conversion times."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.chip.atd import CHANNEL_MAP, CHANNELS, Atd, conversion_us


def test_transfer_function_end_points_and_mid_scale() -> None:
    atd = Atd()
    assert atd.code(0.0) == 0 and atd.code(5.0) == 1023
    assert atd.code(2.5) == 512
    assert atd.lsb_volts == pytest.approx(5.0 / 1024)
    assert atd.code(5.0 - 1.6 * atd.lsb_volts) == 1022 and atd.code(5.0 - 1.4 * atd.lsb_volts) == 1023
    assert atd.code(atd.lsb_volts * 0.49) == 0 and atd.code(atd.lsb_volts * 0.51) == 1
    assert atd.clipped == 0


def test_the_8_bit_mode_has_a_quarter_of_the_codes() -> None:
    atd = Atd(bits=8)
    assert atd.code(0.0) == 0 and atd.code(5.0) == 255 and atd.code(2.5) == 128
    assert atd.lsb_volts == pytest.approx(5.0 / 256)
    assert atd.code(5.0 - 1.6 * atd.lsb_volts) == 254 and atd.code(5.0 - 1.4 * atd.lsb_volts) == 255
    assert atd.code(atd.lsb_volts * 0.49) == 0 and atd.code(atd.lsb_volts * 0.51) == 1


@given(st.floats(-0.5, 5.5), st.sampled_from([8, 10]))
def test_code_is_monotone_bounded_and_within_half_lsb(v: float, bits: int) -> None:
    atd = Atd(bits=bits)
    c = atd.code(v)
    assert 0 <= c <= (1 << bits) - 1
    if 0.0 <= v <= 5.0 - 1.5 * atd.lsb_volts:
        assert abs(c * atd.lsb_volts - v) <= atd.lsb_volts / 2 + 1e-12
    assert atd.code(v + 0.01) >= c


@settings(deadline=None)  # the first example loads the compiled kernel
@given(st.lists(st.floats(-1.0, 6.0), min_size=CHANNELS, max_size=CHANNELS), st.sampled_from([8, 10]))
def test_a_sequence_converts_as_code_and_sums_in_the_10_bit_scale(volts: list[float], bits: int) -> None:
    """The compiled sequence gives `code`'s result in each register (right-justified, DJM = 1), and the
    ISR's sums take an 8-bit result shifted two left, so the firmware's scale is the same in both modes."""
    atd, ref = Atd(bits=bits), Atd(bits=bits)
    sums = np.zeros(10, dtype=np.int64)
    atd.convert(volts, 10, sums)
    codes = [ref.code(v) for v in volts[:10]]
    assert atd.results[:10].tolist() == codes
    assert sums.tolist() == [c << (10 - bits) for c in codes]
    assert atd.clipped == ref.clipped


def test_conversion_times_are_the_data_sheet_s() -> None:
    """NCONV10 = 14 and NCONV8 = 12 ATD clocks at 2 MHz; a sequence of the ten wired channels."""
    assert conversion_us(10) == 7.0 and conversion_us(8) == 6.0
    assert Atd().sequence_us(10) == 70.0 and Atd(bits=8).sequence_us(10) == 60.0
    for bad in (12, 0, True):
        with pytest.raises(ValueError, match="converts 8 or 10 bits"):
            Atd(bits=bad)


def test_inputs_are_clipped_to_the_rails_and_counted() -> None:
    atd = Atd(vrl=1.0, vrh=4.0)
    assert atd.code(-3.0) == 0 and atd.code(12.0) == 1023 and atd.code(math.nan) == 0
    assert atd.clipped == 3


def test_channel_map_and_sequence() -> None:
    atd = Atd()
    volts = [0.3 * i for i in range(CHANNELS)]
    res = atd.convert(volts)
    assert len(res) == CHANNELS
    assert atd.read("gyro_roll") == 0 and atd.read("battery") == atd.code(2.7)
    assert CHANNEL_MAP["accel_z"] == 8 and max(CHANNEL_MAP.values()) == 9
    with pytest.raises(ValueError, match="16 channels"):
        atd.convert(volts[:10])
    with pytest.raises(ValueError, match="VRH > VRL"):
        Atd(vrl=5.0, vrh=0.0)
