"""Geodetic positions (WGS-84 latitude, longitude, altitude) to a local NED frame and back.

A flat-earth (local tangent plane) projection about a reference point, as autopilots use for
their local frame: north and east are arc lengths on the WGS-84 ellipsoid's meridian and
parallel through the reference (radii of curvature M and N at its latitude, at its height),
down is the altitude difference. Good to millimetres within a few hundred metres of the
reference; the field a mission flies in is that small.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

WGS84_A_M = 6_378_137.0  # semi-major axis
WGS84_F = 1.0 / 298.257_223_563  # flattening
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  # first eccentricity squared


@dataclass(frozen=True)
class GeodeticPoint:
    """A WGS-84 position: degrees, and metres above mean sea level (AMSL)."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


def radii_of_curvature_m(lat_deg: float) -> tuple[float, float]:
    """(M, N): the meridian and prime-vertical radii of curvature at a latitude [m]."""
    s = math.sin(math.radians(lat_deg))
    w2 = 1.0 - WGS84_E2 * s * s
    return WGS84_A_M * (1.0 - WGS84_E2) / w2**1.5, WGS84_A_M / math.sqrt(w2)


def _wrapped_deg(delta_deg: float) -> float:
    """A longitude (difference) in [-180, 180): the short way round the antimeridian."""
    return delta_deg - 360.0 * math.floor((delta_deg + 180.0) / 360.0)


def ned_from_geodetic_m(point: GeodeticPoint, ref: GeodeticPoint) -> tuple[float, float, float]:
    """(north_m, east_m, down_m) of `point` in the local frame at `ref`."""
    m, n = radii_of_curvature_m(ref.lat_deg)
    h = ref.alt_amsl_m
    north = math.radians(point.lat_deg - ref.lat_deg) * (m + h)
    east = (
        math.radians(_wrapped_deg(point.lon_deg - ref.lon_deg))
        * (n + h) * math.cos(math.radians(ref.lat_deg))
    )  # fmt: skip
    return north, east, ref.alt_amsl_m - point.alt_amsl_m


def geodetic_from_ned(
    north_m: float, east_m: float, down_m: float, ref: GeodeticPoint
) -> GeodeticPoint:
    """The inverse of ned_from_geodetic_m."""
    m, n = radii_of_curvature_m(ref.lat_deg)
    h = ref.alt_amsl_m
    lat = ref.lat_deg + math.degrees(north_m / (m + h))
    lon = ref.lon_deg + math.degrees(east_m / ((n + h) * math.cos(math.radians(ref.lat_deg))))
    return GeodeticPoint(lat, _wrapped_deg(lon), ref.alt_amsl_m - down_m)


def horizontal_distance_m(a: GeodeticPoint, b: GeodeticPoint) -> float:
    """Distance between two points on the local plane at `b` [m] (for a sanity check of a few
    hundred metres; far apart it is only an order of magnitude)."""
    north, east, _ = ned_from_geodetic_m(a, b)
    return math.hypot(north, east)
