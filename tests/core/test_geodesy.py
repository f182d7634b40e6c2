"""Geodetic to local NED, against independent oracles: the closed-form ECEF route to an East-
North-Up tangent plane, and the published WGS-84 lengths of a degree."""

import math

import pytest

from qball_gcs.core.geodesy import (
    GeodeticPoint,
    geodetic_from_ned,
    horizontal_distance_m,
    ned_from_geodetic_m,
)

A_M, F = 6_378_137.0, 1 / 298.257223563
E2 = F * (2 - F)
LAB = GeodeticPoint(45.4972, -73.5790, 40.0)


def ecef_m(p: GeodeticPoint) -> tuple[float, float, float]:
    lat, lon = math.radians(p.lat_deg), math.radians(p.lon_deg)
    n = A_M / math.sqrt(1 - E2 * math.sin(lat) ** 2)
    return (
        (n + p.alt_amsl_m) * math.cos(lat) * math.cos(lon),
        (n + p.alt_amsl_m) * math.cos(lat) * math.sin(lon),
        (n * (1 - E2) + p.alt_amsl_m) * math.sin(lat),
    )


def enu_m(p: GeodeticPoint, ref: GeodeticPoint) -> tuple[float, float, float]:
    """East, north, up of p on the tangent plane at ref, by rotating the ECEF difference."""
    x, y, z = (a - b for a, b in zip(ecef_m(p), ecef_m(ref), strict=True))
    lat, lon = math.radians(ref.lat_deg), math.radians(ref.lon_deg)
    east = -math.sin(lon) * x + math.cos(lon) * y
    north = (-math.sin(lat) * math.cos(lon) * x - math.sin(lat) * math.sin(lon) * y
             + math.cos(lat) * z)  # fmt: skip
    up = math.cos(lat) * math.cos(lon) * x + math.cos(lat) * math.sin(lon) * y + math.sin(lat) * z
    return east, north, up


@pytest.mark.parametrize("ref", [LAB, GeodeticPoint(-35.363, 149.165, 584.0),
                                 GeodeticPoint(0.0, 179.9999, 0.0),
                                 GeodeticPoint(78.2, 15.6, 10.0)])  # fmt: skip
@pytest.mark.parametrize("north_m, east_m, up_m", [(1.5, 0, 0.3), (0, -1.5, 0), (10, 10, 2),
                                                   (-100, 30, 5), (250, -300, 40)])  # fmt: skip
def test_flat_earth_matches_the_tangent_plane(ref, north_m, east_m, up_m):
    point = geodetic_from_ned(north_m, east_m, -up_m, ref)
    north, east, down = ned_from_geodetic_m(point, ref)
    e_true, n_true, u_true = enu_m(point, ref)
    d = math.hypot(north_m, east_m)
    # Flat earth and the tangent plane part by the curvature: of order (1 + tan lat) d^2 / R
    # horizontally (the parallels curve; 3 mm at 100 m at 45 deg), and the drop d^2 / 2R
    # vertically (down is the altitude difference).
    horizontal_tol = (1 + abs(math.tan(math.radians(ref.lat_deg)))) * d * d / A_M + 1e-6
    assert north == pytest.approx(n_true, abs=horizontal_tol)
    assert east == pytest.approx(e_true, abs=horizontal_tol)
    assert -down == pytest.approx(up_m, abs=1e-9)
    assert u_true == pytest.approx(up_m - d * d / (2 * A_M), abs=horizontal_tol)


def test_round_trip():
    for north, east, down in [(0.0, 0.0, 0.0), (1.5, -2.0, -0.3), (-700.0, 450.0, 12.0)]:
        back = ned_from_geodetic_m(geodetic_from_ned(north, east, down, LAB), LAB)
        assert back == pytest.approx((north, east, down), abs=1e-9)


@pytest.mark.parametrize("lat_deg", [0.0, 30.0, 45.4972, 60.0])
def test_published_degree_lengths(lat_deg):
    # The WGS-84 length of a degree, as the published series give it (good to about 1 cm):
    # latitude 111132.954 - 559.822 cos 2phi + 1.175 cos 4phi, longitude 111412.84 cos phi
    # - 93.5 cos 3phi + 0.118 cos 5phi [m]. Measured here over a thousandth of a degree.
    phi = math.radians(lat_deg)
    per_lat = 111_132.954 - 559.822 * math.cos(2 * phi) + 1.175 * math.cos(4 * phi)
    per_lon = 111_412.84 * math.cos(phi) - 93.5 * math.cos(3 * phi) + 0.118 * math.cos(5 * phi)
    south = GeodeticPoint(lat_deg - 0.0005, 10.0, 0.0)
    north, _, _ = ned_from_geodetic_m(GeodeticPoint(lat_deg + 0.0005, 10.0, 0.0), south)
    ref = GeodeticPoint(lat_deg, 10.0, 0.0)
    _, east, _ = ned_from_geodetic_m(GeodeticPoint(lat_deg, 10.001, 0.0), ref)
    assert north * 1000 == pytest.approx(per_lat, abs=0.05)
    assert east * 1000 == pytest.approx(per_lon, abs=0.05)


def test_across_the_antimeridian():
    ref = GeodeticPoint(0.0, 179.99999, 0.0)
    _, east, _ = ned_from_geodetic_m(GeodeticPoint(0.0, -179.99999, 0.0), ref)
    assert east == pytest.approx(2.226, abs=0.001)  # 2e-5 deg east, not 360 deg west
    assert horizontal_distance_m(GeodeticPoint(0.0, -179.99999, 0.0), ref) < 3.0
