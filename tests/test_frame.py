"""The local frame is pyproj's azimuthal equidistant projection and inverts exactly."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from pyproj import Geod

from planner.frame import LocalFrame

lats = st.floats(-80, 80)
lons = st.floats(-179, 179)


@settings(max_examples=60, deadline=None)
@given(lats, lons, st.floats(0, 2 * math.pi), st.floats(0, 800_000))
def test_round_trip_below_a_millimetre(lat0, lon0, bearing, dist):
    frame = LocalFrame(lat0, lon0)
    x, y = dist * math.sin(bearing), dist * math.cos(bearing)
    lat, lon = frame.to_geodetic(x, y)
    x2, y2 = frame.to_local(lat, lon)
    assert math.hypot(x2 - x, y2 - y) < 1e-3


def test_distances_from_origin_are_geodesic():
    # azimuthal equidistant: the distance from the centre is the true geodesic distance
    frame = LocalFrame(45.75, 126.63)
    geod = Geod(ellps="WGS84")
    for x, y in [(120_000.0, 0.0), (0.0, -80_000.0), (500_000.0, 500_000.0)]:
        lat, lon = frame.to_geodetic(x, y)
        _, _, d = geod.inv(126.63, 45.75, lon, lat)
        assert abs(d - math.hypot(x, y)) < 1e-3


def test_axes_are_east_and_north():
    frame = LocalFrame(10.0, 20.0)
    lat_e, lon_e = frame.to_geodetic(1000.0, 0.0)
    lat_n, lon_n = frame.to_geodetic(0.0, 1000.0)
    assert lon_e > 20.0 and abs(lat_e - 10.0) < 1e-6
    assert lat_n > 10.0 and abs(lon_n - 20.0) < 1e-9


def test_arrays_in_arrays_out():
    frame = LocalFrame(45.75, 126.63)
    xs = np.array([0.0, 1000.0, -5000.0])
    ys = np.array([0.0, 2000.0, 7000.0])
    lat, lon = frame.to_geodetic(xs, ys)
    assert lat.shape == (3,) and lon.shape == (3,)
    x2, y2 = frame.to_local(lat, lon)
    np.testing.assert_allclose(x2, xs, atol=1e-6)
    np.testing.assert_allclose(y2, ys, atol=1e-6)
