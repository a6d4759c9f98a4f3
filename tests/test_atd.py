"""ATD against its data-sheet transfer function: 10 bits, VRL/VRH, clipping, the channel map."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_model.atd import CHANNEL_MAP, CHANNELS, Atd


def test_transfer_function_end_points_and_mid_scale() -> None:
    atd = Atd()
    assert atd.code(0.0) == 0 and atd.code(5.0) == 1023
    assert atd.code(2.5) == 512
    assert atd.lsb_volts == pytest.approx(5.0 / 1024)
    assert atd.code(5.0 - 1.6 * atd.lsb_volts) == 1022 and atd.code(5.0 - 1.4 * atd.lsb_volts) == 1023
    assert atd.code(atd.lsb_volts * 0.49) == 0 and atd.code(atd.lsb_volts * 0.51) == 1
    assert atd.clipped == 0


@given(st.floats(-0.5, 5.5))
def test_code_is_monotone_bounded_and_within_half_lsb(v: float) -> None:
    atd = Atd()
    c = atd.code(v)
    assert 0 <= c <= 1023
    if 0.0 <= v <= 5.0 - 1.5 * atd.lsb_volts:
        assert abs(c * atd.lsb_volts - v) <= atd.lsb_volts / 2 + 1e-12
    assert atd.code(v + 0.01) >= c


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
