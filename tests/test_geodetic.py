"""The geodetic conversions written out on floats against pymap3d, their reference."""

from __future__ import annotations

import math

import pymap3d
from hypothesis import given, settings
from hypothesis import strategies as st

from hexlink.geometry import LocalGeodetic, geodetic_to_ned, ned_to_geodetic

_HOMES = st.tuples(st.floats(-89.0, 89.0), st.floats(-180.0, 180.0), st.floats(-400.0, 5000.0))
_OFFSETS = st.tuples(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), st.floats(-500.0, 500.0))


@settings(max_examples=3000, deadline=None)
@given(_HOMES, _OFFSETS)
def test_geodetic_to_ned_is_pymap3ds_to_the_bit(home, offset):
    """The filter fuses every GPS fix through geodetic_to_ned: the same bits as pymap3d's
    geodetic2ned, so that flights on the estimate did not change when it was written out."""
    lat, lon, alt = home[0] + offset[0], home[1] + offset[1], home[2] + offset[2]
    expected = tuple(float(v) for v in pymap3d.geodetic2ned(lat, lon, alt, *home))
    assert geodetic_to_ned(lat, lon, alt, home) == expected


@settings(max_examples=500, deadline=None)
@given(_HOMES, st.tuples(st.floats(-5000.0, 5000.0), st.floats(-5000.0, 5000.0), st.floats(-3000.0, 300.0)))
def test_local_geodetic_agrees_with_pymap3d(home, ned):
    """LocalGeodetic (the GPS model, the telemetry) against ned_to_geodetic (pymap3d)."""
    lat, lon, alt = LocalGeodetic(home)(*ned)
    ref = ned_to_geodetic(*ned, home)
    assert math.isclose(lat, ref[0], abs_tol=1e-12)
    assert math.isclose((lon - ref[1] + 180.0) % 360.0 - 180.0, 0.0, abs_tol=1e-11)
    assert math.isclose(alt, ref[2], abs_tol=1e-7)


def test_a_round_trip_comes_back_within_a_micrometre():
    home = (47.397742, 8.545594, 488.0)
    for point in ((1234.5, -678.9, -42.0), (-20000.0, 15000.0, 120.0), (0.0, 0.0, 0.0)):
        back = geodetic_to_ned(*LocalGeodetic(home)(*point), home)
        assert max(abs(b - p) for b, p in zip(back, point)) < 1e-6
