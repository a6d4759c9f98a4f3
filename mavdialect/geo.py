"""Local NED about a home origin <-> latitude, longitude and altitude: what a map or a planner works in.

The paper's aircraft has a position fix in a local frame, not a GPS. A ground station plans in latitude and
longitude, so the vehicle places its local frame on the map at a home origin (HOME_LAT, HOME_LON,
HOME_ALT: the local frame's (0, 0, 0), which GPS_GLOBAL_ORIGIN reports) and converts through it, as
ArduPilot converts its offsets: a north or east offset is an arc on a sphere of WGS-84's equatorial radius,
the longitude scaled by cos(the origin's latitude). Over the few hundred metres this aircraft flies that
is about 1 cm from a tangent plane (300 m north and east) and up to 0.3% of the offset from the WGS-84
ellipsoid; the vehicle converts both ways with the same model, so what goes in comes back. Altitudes are
metres above mean sea level; down is minus up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

EARTH_RADIUS_M = 6_378_137.0  # WGS-84's equatorial radius
LAT_DEG, LON_DEG = 90.0, 180.0  # a latitude and a longitude are within +- these: past them no place is
MAX_ABS_LAT_DEG = 89.0  # nearer the poles a metre east is too many degrees of longitude to convert this way
ALT_RANGE_M = (-500.0, 9000.0)  # a home origin's altitude above mean sea level


@dataclass(frozen=True)
class Origin:
    """Where the local frame's (0, 0, 0) is: degrees, degrees, metres above mean sea level."""

    lat: float
    lon: float
    alt: float

    def __post_init__(self) -> None:
        why = check_origin(self.lat, self.lon, self.alt)
        if why:
            raise ValueError(why)


def check_origin(lat: float, lon: float, alt: float) -> str:
    """Why (lat, lon, alt) cannot be a home origin, or "" if it can."""
    if not all(math.isfinite(v) for v in (lat, lon, alt)):
        return f"a home origin must be finite numbers, got {lat:g}, {lon:g}, {alt:g}"
    if abs(lat) > MAX_ABS_LAT_DEG:
        return f"home latitude {lat:g} is outside +-{MAX_ABS_LAT_DEG:g} deg"
    if not is_longitude(lon):
        return f"home longitude {lon:g} is outside +-{LON_DEG:g} deg"
    if not ALT_RANGE_M[0] <= alt <= ALT_RANGE_M[1]:
        return f"home altitude {alt:g} m is outside {ALT_RANGE_M[0]:g} .. {ALT_RANGE_M[1]:g} m"
    return ""


def is_latitude(deg: float) -> bool:
    """A number of degrees that is a latitude: finite, within +-LAT_DEG. Past it a position is no place,
    and converting it would fly a wrapped or mirrored one, so a field carrying it is refused."""
    return math.isfinite(deg) and abs(deg) <= LAT_DEG


def is_longitude(deg: float) -> bool:
    """A number of degrees that is a longitude: finite, within +-LON_DEG (`to_local` wraps a longitude the
    short way round, so one past it would be taken as a place 360 degrees off)."""
    return math.isfinite(deg) and abs(deg) <= LON_DEG


def parse_origin(text: str) -> Origin:
    """LAT,LON,ALT (degrees, degrees, metres above mean sea level): the firmware's home origin. A heading
    is where the aircraft points, the sim's (`parse_home`), so the firmware refuses one rather than
    ignore it."""
    origin, heading = parse_home(text)
    if heading is not None:
        raise ValueError(f"home {text!r}: the heading is where the aircraft stands, not a firmware setting: "
                         "give it to quadsitl-sim --heading, or to quadsitl up or fly as LAT,LON,ALT,HDG")
    return origin


def parse_home(text: str) -> tuple[Origin, float | None]:
    """LAT,LON,ALT[,HDG], as ArduPilot SITL's --home: the origin, and the heading the aircraft starts at
    (degrees clockwise from north, 0 .. 360; None if not given)."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) not in (3, 4):
        raise ValueError(f"home {text!r}: expected LAT,LON,ALT or LAT,LON,ALT,HDG")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise ValueError(f"home {text!r}: LAT,LON,ALT,HDG must be numbers") from None
    heading = vals[3] if len(vals) == 4 else None
    if heading is not None:
        why = check_heading(heading)
        if why:
            raise ValueError(f"home {text!r}: {why}")
    return Origin(*vals[:3]), heading


def check_heading(deg: float) -> str:
    """Why `deg` cannot be a starting heading, or "" if it can."""
    if not (math.isfinite(deg) and 0.0 <= deg <= 360.0):
        return f"heading {deg:g} deg is outside 0 .. 360 (clockwise from north)"
    return ""


def to_global(o: Origin, n: float, e: float, d: float) -> tuple[float, float, float]:
    """A local NED position (m) as latitude, longitude (deg) and altitude (m above mean sea level)."""
    lat = o.lat + math.degrees(n / EARTH_RADIUS_M)
    lon = o.lon + math.degrees(e / (EARTH_RADIUS_M * math.cos(math.radians(o.lat))))
    return lat, (lon + 180.0) % 360.0 - 180.0, o.alt - d


def to_local(o: Origin, lat: float, lon: float, alt: float) -> tuple[float, float, float]:
    """Latitude, longitude (deg) and altitude (m above mean sea level) as local NED (m)."""
    dlon = (lon - o.lon + 180.0) % 360.0 - 180.0  # the short way across the antimeridian
    n = math.radians(lat - o.lat) * EARTH_RADIUS_M
    e = math.radians(dlon) * EARTH_RADIUS_M * math.cos(math.radians(o.lat))
    return n, e, o.alt - alt


def to_e7(deg: float) -> int:
    """Degrees as MAVLink's int32 degE7."""
    return round(deg * 1e7)
