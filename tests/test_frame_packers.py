"""The plant link's per-step encoders (hexlink.frame_packers, the plant outbox's state datagram,
the companion's controls) give exactly pymavlink's bytes: same payload, length, checksum,
sequence numbers and, on a signed link, signatures and timestamps."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from hexlink.airframe import PlanarHexParams
from hexlink.frame_packers import HeadPacker
from hexlink.plant_link import (
    CONTROLS_LAYOUT,
    ODOMETRY_LAYOUT,
    PLANT_COMPONENT_ID,
    normalized_controls,
    pack_controls,
)
from hexlink.state import VehicleState
from sim.plant_packets import PlantOutbox, flat_earth

KEY = bytes(range(32))
f32 = st.floats(width=32)  # what float32 holds: NaN and infinities included
uint8 = st.integers(0, 255)


def _mav(system: int, component: int, stamp: int | None = None, link_id: int = 0) -> mavlink.MAVLink:
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    if stamp is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing = KEY, True
        mav.signing.link_id, mav.signing.timestamp = link_id, stamp
    return mav


def _same_bytes(ours: bytes, theirs: bytes) -> bool:
    # NaN payloads compare by bytes, which is what this checks.
    return ours == bytes(theirs)


_COVARIANCE = (math.nan,) + (0.0,) * 20


@settings(max_examples=60, deadline=None)
@given(time_us=st.integers(0, 2**64 - 1), floats=st.lists(f32, min_size=13, max_size=13), seq=uint8,
       system=uint8, component=uint8, reset=uint8, quality=st.integers(1, 100),
       stamp=st.none() | st.integers(0, 2**48 - 100))
def test_odometry_from_its_head_is_pymavlinks_packet(time_us, floats, seq, system, component, reset, quality, stamp):
    tail = (*_COVARIANCE, *_COVARIANCE, 1, 1, reset, 1, quality)
    packer = HeadPacker(ODOMETRY_LAYOUT, 14, tail)
    theirs = _mav(system, component, stamp, link_id=5)
    theirs.seq = seq
    expected = theirs.odometry_encode(time_us, 1, 1, *floats[0:3], floats[3:7], *floats[7:13], list(_COVARIANCE),
                                      list(_COVARIANCE), reset, 1, quality).pack(theirs)
    ours = _mav(system, component, stamp, link_id=5)
    signing = ours.signing if stamp is not None else None
    assert _same_bytes(packer.pack(seq, system, component, time_us, *floats, signing=signing), expected)
    assert _same_bytes(ODOMETRY_LAYOUT.pack(seq, system, component, time_us, *floats, *tail, signing=None if stamp is None
                                            else _mav(system, component, stamp, 5).signing), expected)
    if stamp is not None:  # one timestamp tick per signed packet, as pymavlink moves it
        assert ours.signing.timestamp == theirs.signing.timestamp == stamp + 1


def test_a_tail_ending_in_zero_or_of_the_wrong_length_is_refused():
    with pytest.raises(ValueError, match="not zero"):
        HeadPacker(ODOMETRY_LAYOUT, 14, (*_COVARIANCE, *_COVARIANCE, 1, 1, 0, 1, 0))
    with pytest.raises(ValueError, match="wire values"):
        HeadPacker(ODOMETRY_LAYOUT, 13, (*_COVARIANCE, *_COVARIANCE, 1, 1, 0, 1, 100))


@settings(max_examples=60, deadline=None)
@given(time_us=st.integers(0, 2**64 - 1), thrusts=st.lists(st.floats(-200.0, 200.0) | st.just(math.nan),
                                                          min_size=6, max_size=6),
       flying=st.booleans(), seq=uint8, stamp=st.none() | st.integers(0, 2**48 - 100))
def test_the_companions_controls_are_pymavlinks_packet(time_us, thrusts, flying, seq, stamp):
    airframe = PlanarHexParams()
    ours, theirs = _mav(7, 1, stamp, 2), _mav(7, 1, stamp, 2)
    ours.seq = theirs.seq = seq
    controls = normalized_controls(thrusts, airframe) + [0.0] * 10 if flying else [0.0] * 16
    expected = theirs.hil_actuator_controls_encode(time_us, controls, 128 if flying else 0, 1).pack(theirs)
    assert pack_controls(ours, time_us, thrusts, airframe, flying) == expected
    assert ours.seq == (seq + 1) & 0xFF
    decoded = CONTROLS_LAYOUT.unpack(expected)
    assert decoded[0] == time_us and decoded[-1] == (128 if flying else 0)


def _reference_state_datagram(outbox_mav, s: VehicleState, time_us: int, previous_velocity, period_s: float,
                              gravity: float, home, reset: int) -> bytes:
    """The state datagram as pymavlink packs it from the plant link's definitions
    (sim/plant_packets.py's module docstring), computed here without the outbox."""
    n, e, d = s.position_ned_m
    vn, ve, vd = s.velocity_ned_mps
    lat, lon, alt = flat_earth(home)(n, e, d)
    out = outbox_mav.odometry_encode(time_us, 1, 1, n, e, d, list(s.quaternion), vn, ve, vd, *s.body_rates_radps,
                                     list(_COVARIANCE), list(_COVARIANCE), reset, 1, 100).pack(outbox_mav)
    outbox_mav.seq = (outbox_mav.seq + 1) & 0xFF
    a = [(v - pv) / period_s for v, pv in zip(s.velocity_ned_mps, previous_velocity)]
    a[2] -= gravity
    w, x, y, z = s.quaternion
    acc = ((1 - 2 * (y * y + z * z)) * a[0] + 2 * (x * y + w * z) * a[1] + 2 * (x * z - w * y) * a[2],
           2 * (x * y - w * z) * a[0] + (1 - 2 * (x * x + z * z)) * a[1] + 2 * (y * z + w * x) * a[2],
           2 * (x * z + w * y) * a[0] + 2 * (y * z - w * x) * a[1] + (1 - 2 * (x * x + y * y)) * a[2])

    def int16(v):
        return max(-32768, min(32767, round(v))) if math.isfinite(v) else 0

    speed = math.sqrt(vn * vn + ve * ve + vd * vd) * 100.0
    speed = max(0, min(65535, round(speed))) if math.isfinite(speed) else 0
    out += outbox_mav.hil_state_quaternion_encode(
        time_us, list(s.quaternion), *s.body_rates_radps, lat, lon, alt, int16(vn * 100.0), int16(ve * 100.0),
        int16(vd * 100.0), speed, speed, *(int16(c * 1000.0 / 9.80665) for c in acc)).pack(outbox_mav)
    outbox_mav.seq = (outbox_mav.seq + 1) & 0xFF
    return out


big = st.floats(-1e5, 1e5) | st.sampled_from([math.nan, math.inf, -math.inf, 400.0, -400.0, 0.0])


@settings(max_examples=60, deadline=None)
@given(position=st.tuples(big, big, big), velocity=st.tuples(big, big, big),
       previous=st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-50, 50)),
       quaternion=st.tuples(*[st.floats(-1.0, 1.0)] * 4), rates=st.tuples(big, big, big),
       time_us=st.integers(0, 2**63), seq=uint8, signed=st.booleans())
def test_the_plants_state_datagram_is_pymavlinks_packets(position, velocity, previous, quaternion, rates, time_us,
                                                         seq, signed):
    home = (47.397742, 8.545594, 488.0)
    outbox = PlantOutbox(home=home, period_s=0.004, gravity_mps2=9.81, wind=None,
                         signing_key=KEY if signed else None, say=lambda _line: None)
    outbox.mav.seq = seq
    outbox._previous_velocity = previous
    stamp = outbox.mav.signing.timestamp if signed else None
    reference = _mav(1, PLANT_COMPONENT_ID, stamp, outbox.mav.signing.link_id if signed else 0)
    reference.seq = seq
    s = VehicleState(time_us / 1e6, position, velocity, quaternion, rates)
    try:
        expected = _reference_state_datagram(reference, s, time_us, previous, 0.004, 9.81, home, outbox.reset_counter)
    except (OverflowError, ValueError, struct.error) as exc:  # a value the wire cannot carry: refused alike
        with pytest.raises(type(exc)):
            outbox.state(s, time_us, time_us / 1e6, ())
        return
    assert outbox.state(s, time_us, time_us / 1e6, ()) == expected
    assert outbox.mav.seq == reference.seq
    # Element by element, NaN equal to NaN (a compiled outbox keeps new float objects, and
    # tuples compare NaN by identity).
    assert all(a == b or (math.isnan(a) and math.isnan(b)) for a, b in zip(outbox._previous_velocity, velocity,
                                                                          strict=True))
    # The next state too (the previous velocity carried over, the packer reused).
    assert outbox.state(s, time_us + 4000, time_us / 1e6, ()) == _reference_state_datagram(
        reference, s, time_us + 4000, velocity, 0.004, 9.81, home, outbox.reset_counter)
    # A new reset counter (a plant's setter) is a new tail.
    outbox.reset_counter = (outbox.reset_counter + 1) % 256
    assert outbox.state(s, time_us, time_us / 1e6, ()) == _reference_state_datagram(
        reference, s, time_us, velocity, 0.004, 9.81, home, outbox.reset_counter)
