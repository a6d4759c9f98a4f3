"""The home origin: local NED <-> latitude, longitude and altitude, checked against the Earth's figures."""

from __future__ import annotations

import math
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavdialect.geo import EARTH_RADIUS_M, Origin, parse_home, parse_origin, to_e7, to_global, to_local

CMAC = Origin(-35.363261, 149.165230, 584.0)


def test_a_degree_of_latitude_is_111_km_and_of_longitude_that_times_cos_lat() -> None:
    lat, lon, alt = to_global(CMAC, 1000.0, 0.0, 0.0)
    assert (lat - CMAC.lat) * 111_319.49 == pytest.approx(1000.0, rel=1e-6) and lon == CMAC.lon
    lat, lon, alt = to_global(Origin(60.0, 10.0, 0.0), 0.0, 1000.0, -20.0)
    assert (lon - 10.0) * 111_319.49 * 0.5 == pytest.approx(1000.0, rel=1e-6)  # cos 60 deg = 1/2
    assert lat == 60.0 and alt == 20.0  # 20 m up
    assert 2 * math.pi * EARTH_RADIUS_M / 360 == pytest.approx(111_319.49, rel=1e-7)


@settings(deadline=None)
@given(st.floats(-89, 89), st.floats(-180, 180), st.floats(-500, 9000),
       st.floats(-2000, 2000), st.floats(-2000, 2000), st.floats(-500, 500))
def test_local_to_global_and_back_is_exact_to_a_micrometre(lat: float, lon: float, alt: float, n: float,
                                                             e: float, d: float) -> None:
    o = Origin(lat, lon, alt)
    back = to_local(o, *to_global(o, n, e, d))
    assert back == pytest.approx((n, e, d), abs=1e-6 * max(1.0, 1 / math.cos(math.radians(lat))))


def test_across_the_antimeridian_east_stays_east() -> None:
    o = Origin(0.0, 179.9999, 0.0)
    lat, lon, _ = to_global(o, 0.0, 100.0, 0.0)
    assert -180.0 <= lon < -179.99  # wrapped
    assert to_local(o, lat, lon, 0.0)[1] == pytest.approx(100.0, abs=1e-6)


def test_degrees_e7() -> None:
    assert to_e7(CMAC.lat) == -353632610 and to_e7(CMAC.lon) == 1491652300


@pytest.mark.parametrize(("text", "needle"), [
    ("-35.363261,149.165230,584,353", "the heading is where the aircraft stands, not a firmware setting"),
    ("1,2", "expected LAT,LON,ALT"),
    ("a,b,c", "must be numbers"),
    ("95,0,0", "latitude 95 is outside +-89 deg"),
    ("0,200,0", "longitude 200 is outside +-180 deg"),
    ("0,0,20000", "altitude 20000 m is outside -500 .. 9000 m"),
    ("nan,0,0", "must be finite"),
])
def test_a_home_that_cannot_be_is_refused_with_the_reason(text: str, needle: str) -> None:
    with pytest.raises(ValueError, match=re.escape(needle)):
        parse_origin(text)
    assert parse_origin(" 51.08, -114.13 , 1111 ") == Origin(51.08, -114.13, 1111.0)


def test_a_home_with_a_heading_as_arducopter_s_sitl_takes_it() -> None:
    assert parse_home("-35.363261,149.165230,584,353") == (Origin(-35.363261, 149.16523, 584.0), 353.0)
    assert parse_home("1,2,3") == (Origin(1.0, 2.0, 3.0), None)
    for bad, needle in (("1,2,3,361", "heading 361 deg is outside 0 .. 360"), ("1,2,3,nan", "heading nan"),
                        ("1,2,3,4,5", "expected LAT,LON,ALT or LAT,LON,ALT,HDG")):
        with pytest.raises(ValueError, match=re.escape(needle)):
            parse_home(bad)
