"""MAV_CMD_PREFLIGHT_CALIBRATION (hexlink/vehicle/calibration.py): the vehicle's answers and
PX4's "[cal]" texts, sans-IO, with a pymavlink peer over UDP, and MAVSDK's Calibration plugin."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2
from sitl_helpers import Probe, Process, free_udp_port, hexlink_command

from hexlink.state import VehicleState
from hexlink.vehicle import Vehicle
from hexlink.vehicle.calibration import COLLECT_S

_CAL = mavlink2.MAV_CMD_PREFLIGHT_CALIBRATION


def _state(t: float, down_m: float = 0.0, rate: float = 0.0) -> VehicleState:
    return VehicleState(t, (0.0, 0.0, down_m), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (rate, 0.0, 0.0))


def _command(*params: float, confirmation: int = 0):
    msg = mavlink2.MAVLink_command_long_message(1, 1, _CAL, confirmation, *params)
    msg.pack(mavlink2.MAVLink(None, srcSystem=255, srcComponent=190))
    return msg


def _landed_vehicle() -> Vehicle:
    vehicle = Vehicle("planar-hex")
    vehicle.observe(_state(0.0), [0.0] * 6, None, 0.0)
    return vehicle


def _texts(msgs) -> list[str]:
    return [m.text for m in msgs if m.get_type() == "STATUSTEXT"]


def _acks(msgs) -> list[int]:
    return [m.result for m in msgs if m.get_type() == "COMMAND_ACK"]


def _run(vehicle: Vehicle, t0: float, rate: float = 0.0) -> list[str]:
    texts = []
    t = t0
    while t < t0 + COLLECT_S + 0.1:
        t += 0.02
        texts += _texts(vehicle.observe(_state(t, rate=rate), [0.0] * 6, None, t))
    return texts


def test_gyro_calibration_says_px4s_texts_in_order():
    vehicle = _landed_vehicle()
    out = vehicle.handle(_command(1, 0, 0, 0, 0, 0, 0), 0.1)
    assert out[0].get_type() == "COMMAND_ACK" and _acks(out) == [mavlink2.MAV_RESULT_ACCEPTED]
    assert _texts(out) == ["[cal] calibration started: 2 gyro", "[cal] progress <0>"]
    texts = _run(vehicle, 0.1)
    assert texts[-2:] == ["[cal] progress <100>", "[cal] calibration done: gyro"]
    progress = [int(t[len("[cal] progress <"):-1]) for t in texts if t.startswith("[cal] progress")]
    assert progress == sorted(progress) and progress[-1] == 100
    assert vehicle._maintenance.calibration.results["gyro"] == (0.0, 0.0, 0.0)


def test_level_and_accelerometer_and_cancel():
    vehicle = _landed_vehicle()
    out = vehicle.handle(_command(0, 0, 0, 0, 2, 0, 0), 0.1)
    assert _texts(out)[0] == "[cal] calibration started: 2 level"
    assert _run(vehicle, 0.1)[-1] == "[cal] calibration done: level"
    out = vehicle.handle(_command(0, 0, 0, 0, 1, 0, 0), 3.0)
    assert _texts(out)[:2] == ["[cal] calibration started: 2 accel", "[cal] simulated vehicle: quick level calibration"]
    assert vehicle.arm(3.1) == "Arming refused: accel calibration in progress"
    out = vehicle.handle(_command(0, 0, 0, 0, 0, 0, 0), 3.2)
    assert _acks(out) == [mavlink2.MAV_RESULT_ACCEPTED] and _texts(out) == ["[cal] calibration cancelled"]
    assert vehicle.arm(3.3) is None


def test_refused_in_the_air_while_armed_and_for_other_sensors():
    vehicle = _landed_vehicle()
    out = vehicle.handle(_command(0, 1, 0, 0, 0, 0, 0), 0.1)  # magnetometer
    assert _acks(out) == [mavlink2.MAV_RESULT_UNSUPPORTED]
    assert vehicle.arm(0.2) is None
    out = vehicle.handle(_command(1, 0, 0, 0, 0, 0, 0), 0.3)
    assert _acks(out) == [mavlink2.MAV_RESULT_TEMPORARILY_REJECTED]
    assert _texts(out)[-1] == "Calibration refused: the vehicle is armed"  # after "Armed" (arm's own)
    vehicle.disarm(0.4, force=True)
    vehicle.observe(_state(1.0, down_m=-5.0), [0.0] * 6, None, 1.0)
    out = vehicle.handle(_command(1, 0, 0, 0, 0, 0, 0), 1.1)
    assert _texts(out)[-1] == "Calibration refused: the vehicle is in the air"


def test_motion_fails_the_calibration():
    vehicle = _landed_vehicle()
    vehicle.handle(_command(1, 0, 0, 0, 0, 0, 0), 0.1)
    texts = _run(vehicle, 0.1, rate=0.3)
    assert texts[0] == "[cal] calibration failed: motion detected"
    assert not vehicle._maintenance.calibration.running


_ANY = st.floats(allow_nan=True, allow_infinity=True, width=32)  # what a COMMAND_LONG can carry


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.lists(_ANY, min_size=7, max_size=7), st.floats(0, 5), st.floats(-1, 1)), max_size=8))
def test_any_calibration_command_never_raises_or_wedges(commands):
    vehicle = _landed_vehicle()
    t = 0.1
    for params, dt, rate in commands:
        t += dt
        out = vehicle.handle(_command(*params), t)
        assert len(_acks(out)) == 1
        vehicle.observe(_state(t, rate=rate), [0.0] * 6, None, t)
    t += COLLECT_S + 0.1
    vehicle.observe(_state(t), [0.0] * 6, None, t)
    assert not vehicle._maintenance.calibration.running  # every calibration ends
    assert all(math.isfinite(v) for r in vehicle._maintenance.calibration.results.values() for v in r)


def test_pymavlink_peer_calibrates_the_gyro_over_udp():
    port = free_udp_port()
    with Process(hexlink_command("sitl", "--lockstep", "--gcs-port", str(port))) as sitl:
        sitl.wait_line(r"ground stations on", 30.0)
        with Probe(("127.0.0.1", port)) as probe:
            probe.wait_for(lambda m: m.get_type() == "SYS_STATUS"
                           and m.onboard_control_sensors_health & mavlink2.MAV_SYS_STATUS_PREARM_CHECK,
                           20.0, "an armable vehicle")
            probe.endpoint.send(probe.endpoint.mav.command_long_encode(1, 1, _CAL, 0, 1, 0, 0, 0, 0, 0, 0),
                                ("127.0.0.1", port))
            ack = probe.wait_for(lambda m: m.get_type() == "COMMAND_ACK" and m.command == _CAL, 10.0, "the ACK")
            assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
            probe.wait_for(lambda m: m.get_type() == "STATUSTEXT" and m.text == "[cal] calibration done: gyro",
                           20.0, "[cal] calibration done: gyro")
