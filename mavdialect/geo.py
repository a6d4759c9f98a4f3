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
    if abs(lon) > 180.0:
        return f"home longitude {lon:g} is outside +-180 deg"
    if not ALT_RANGE_M[0] <= alt <= ALT_RANGE_M[1]:
        return f"home altitude {alt:g} m is outside {ALT_RANGE_M[0]:g} .. {ALT_RANGE_M[1]:g} m"
    return ""


def parse_origin(text: str) -> Origin:
    """LAT,LON,ALT (degrees, degrees, metres above mean sea level), as ArduPilot SITL's --home without its
    heading: this aircraft starts facing north, so a heading is refused rather than ignored."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) == 4:
        raise ValueError(f"home {text!r}: a heading is not supported (the aircraft starts facing north, "
                         "yaw 0); give LAT,LON,ALT")
    if len(parts) != 3:
        raise ValueError(f"home {text!r}: expected LAT,LON,ALT")
    try:
        lat, lon, alt = (float(p) for p in parts)
    except ValueError:
        raise ValueError(f"home {text!r}: LAT,LON,ALT must be numbers") from None
    return Origin(lat, lon, alt)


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
