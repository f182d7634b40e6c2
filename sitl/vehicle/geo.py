"""Where the simulated lab is: the geodetic origin of the local NED frame, converted with the
same WGS-84 tangent plane qball-gcs resolves QGroundControl plans with (core/geodesy.py)."""

from __future__ import annotations

from qball_gcs.core.geodesy import GeodeticPoint, geodetic_from_ned

# The Qball-X4 lab (Concordia University, Montreal), ground level, metres above mean sea level.
ORIGIN_LAT_DEG, ORIGIN_LON_DEG, ORIGIN_ALT_M = 45.4972, -73.5790, 40.0
ORIGIN = GeodeticPoint(ORIGIN_LAT_DEG, ORIGIN_LON_DEG, ORIGIN_ALT_M)


def amsl_m(down_m: float) -> float:
    """Altitude above mean sea level of a local NED down coordinate."""
    return ORIGIN_ALT_M - down_m


def geodetic_e7_mm(north_m: float, east_m: float, down_m: float) -> tuple[int, int, int]:
    """(lat degE7, lon degE7, alt AMSL mm) as MAVLink integer fields."""
    point = geodetic_from_ned(north_m, east_m, down_m, ORIGIN)
    return int(point.lat_deg * 1e7), int(point.lon_deg * 1e7), int(point.alt_amsl_m * 1000)
