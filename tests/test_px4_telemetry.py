"""The telemetry a PX4 vehicle sends that hexlink used to leave out (issue 15): VFR_HUD,
ALTITUDE, SERVO_OUTPUT_RAW, normalised ACTUATOR_OUTPUT_STATUS, PROTOCOL_VERSION,
AVAILABLE_MODES / CURRENT_MODE (and DO_SET_STANDARD_MODE), and the answer to PING.

Protocol tests talk to a vehicle on a real UDP socket (:class:`UdpVehicleServer`) from a
plain pymavlink peer built on the development dialect, which knows AVAILABLE_MODES and
CURRENT_MODE; PROTOCOL_VERSION, which no pymavlink 2.4.50 dialect has, is registered in that
parser's map for the test (so its CRC is checked with our definition). Content and rates
are checked sans-IO through the wire codec, with time fed in.
"""

from __future__ import annotations

import math
import select
import socket
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink2
from pymavlink.dialects.v20 import development
from pymavlink.generator.mavcrc import x25crc
from sitl_helpers import wait_until
from udp_vehicle_server import LANDED, UdpVehicleServer, Wire, state_at

from hexlink import telemetry
from hexlink.motor_outputs import MotorRange, normalised_outputs, pwm_outputs, throttle_percent
from hexlink.vehicle import DEFAULT_HOME, Vehicle, custom_mode_of
from hexlink.vehicle.modes import Mode

ACCEPTED = mavlink2.MAV_RESULT_ACCEPTED
DENIED = mavlink2.MAV_RESULT_DENIED
FAILED = mavlink2.MAV_RESULT_FAILED
REQUEST = mavlink2.MAV_CMD_REQUEST_MESSAGE
HOME_AMSL = DEFAULT_HOME[2]


@pytest.fixture
def protocol_version_known(monkeypatch):
    """The development dialect's parser decodes (and CRC-checks) PROTOCOL_VERSION."""
    monkeypatch.setitem(development.mavlink_map, 300, telemetry.MAVLink_protocol_version_message)


class Peer:
    """A pymavlink ground station (255/190) on its own UDP socket, development dialect."""

    def __init__(self, address) -> None:
        self.address = address
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.mav = development.MAVLink(None, srcSystem=255, srcComponent=190)
        self.mav.robust_parsing = True
        self.seen: list = []
        self._next_heartbeat = 0.0

    def close(self) -> None:
        self.sock.close()

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.mav), self.address)

    def command(self, command: int, *params: float) -> None:
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        self.send(development.MAVLink_command_long_message(1, 1, command, 0, *p))

    def _read(self) -> bool:
        if time.monotonic() >= self._next_heartbeat:  # so that the vehicle streams to us
            self._next_heartbeat = time.monotonic() + 0.5
            self.send(development.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
        ready, _, _ = select.select([self.sock], [], [], 0.05)
        if ready:
            data, _ = self.sock.recvfrom(65535)
            self.seen += [m for m in (self.mav.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]
        return True

    def wait_for(self, predicate, what: str, timeout_s: float = 5.0, start: int = 0):
        """The first message seen (from index ``start`` on) for which ``predicate`` holds."""

        def found():
            self._read()
            return next((m for m in self.seen[start:] if predicate(m)), None)

        return wait_until(found, timeout_s, what, poll_s=0.0)

    def ask(self, command: int, *params: float) -> tuple[int, int]:
        """Send a command; the ACK's result and the index just after the ACK in ``seen``."""
        start = len(self.seen)
        self.command(command, *params)
        ack = self.wait_for(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
                            f"the ACK of command {command}", start=start)
        return ack.result, self.seen.index(ack, start) + 1


def of_type(msgs, kind):
    return [m for m in msgs if m.get_type() == kind]


@pytest.fixture
def served():
    """A planar vehicle at 10 m, moving (3, 4, -1) m/s NED, heading east, motors at half."""
    state = state_at((0.0, 0.0, -10.0), velocity=(3.0, 4.0, -1.0), yaw=math.radians(90.0))
    with UdpVehicleServer(Vehicle("planar-hex"), state=state) as server:
        server.thrusts = [12.5] * 6
        peer = Peer(server.address)
        try:
            yield server, peer
        finally:
            peer.close()


# -- over UDP --------------------------------------------------------------------------------


def test_vfr_hud_and_altitude_are_streamed_as_px4_has_them(served):
    _, peer = served
    hud = peer.wait_for(lambda m: m.get_type() == "VFR_HUD", "a VFR_HUD")
    assert hud.groundspeed == pytest.approx(5.0) and hud.airspeed == pytest.approx(5.0)
    assert hud.heading == 90 and hud.throttle == 50
    assert hud.alt == pytest.approx(HOME_AMSL + 10.0, abs=1e-3) and hud.climb == pytest.approx(1.0)
    alt = peer.wait_for(lambda m: m.get_type() == "ALTITUDE", "an ALTITUDE")
    assert alt.altitude_amsl == pytest.approx(HOME_AMSL + 10.0, abs=1e-3)
    assert alt.altitude_monotonic == pytest.approx(alt.altitude_amsl)
    assert (alt.altitude_local, alt.altitude_relative) == pytest.approx((10.0, 10.0))
    assert math.isnan(alt.altitude_terrain) and math.isnan(alt.bottom_clearance)


def test_servo_output_raw_is_pwm_900_disarmed_and_1000_to_2000_armed(served):
    _, peer = served
    raw = peer.wait_for(lambda m: m.get_type() == "SERVO_OUTPUT_RAW", "a SERVO_OUTPUT_RAW")
    assert [getattr(raw, f"servo{i}_raw") for i in range(1, 8)] == [900] * 6 + [0]
    assert raw.port == 0
    # Armed (landed, a valid state, AUTO.LOITER: arming waits on the ground).
    result, after = peer.ask(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert result == ACCEPTED
    raw = peer.wait_for(lambda m: m.get_type() == "SERVO_OUTPUT_RAW", "an armed SERVO_OUTPUT_RAW",
                        start=after)
    assert [getattr(raw, f"servo{i}_raw") for i in range(1, 7)] == [1500] * 6
    status = peer.wait_for(lambda m: m.get_type() == "ACTUATOR_OUTPUT_STATUS", "ACTUATOR_OUTPUT_STATUS",
                           start=after)
    assert status.actuator[:7] == pytest.approx([0.5] * 6 + [0.0])


def test_protocol_version_answers_its_command_and_request_message(served, protocol_version_known):
    _, peer = served
    for command, params in ((mavlink2.MAV_CMD_REQUEST_PROTOCOL_VERSION, (1,)), (REQUEST, (300,))):
        result, after = peer.ask(command, *params)
        assert result == ACCEPTED
        msg = peer.wait_for(lambda m: m.get_type() == "PROTOCOL_VERSION", "PROTOCOL_VERSION", start=after)
        assert (msg.version, msg.min_version, msg.max_version) == (200, 100, 200)
        assert msg.spec_version_hash == [0] * 8 and msg.library_version_hash == [0] * 8


def test_gps_global_origin_is_served_on_request_as_home(served):
    """MAVSDK's get_gps_global_origin() is REQUEST_MESSAGE 49 (it timed out before): the local
    origin, which is home, in degE7 and mm AMSL; never streamed unasked."""
    _, peer = served
    result, after = peer.ask(REQUEST, mavlink2.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)
    assert result == ACCEPTED
    msg = peer.wait_for(lambda m: m.get_type() == "GPS_GLOBAL_ORIGIN", "GPS_GLOBAL_ORIGIN", start=after)
    lat, lon, alt = DEFAULT_HOME
    assert (msg.latitude, msg.longitude, msg.altitude) == (round(lat * 1e7), round(lon * 1e7), round(alt * 1000))
    assert [m for m in peer.seen[:after] if m.get_type() == "GPS_GLOBAL_ORIGIN"] == []


def test_protocol_version_crc_extra_is_mavlinks():
    # MAVLink's CRC extra: the message name and each field's type and name (and array
    # length), in wire order, through X.25; cross-checked on PING, whose value pymavlink has.
    def crc_extra(name, fields):
        crc = x25crc()
        crc.accumulate_str(name + " ")
        for kind, field, length in fields:
            crc.accumulate_str(f"{kind} {field} ")
            if length:
                crc.accumulate([length])
        return (crc.crc & 0xFF) ^ (crc.crc >> 8)

    ping = [("uint64_t", "time_usec", 0), ("uint32_t", "seq", 0), ("uint8_t", "target_system", 0),
            ("uint8_t", "target_component", 0)]
    assert crc_extra("PING", ping) == mavlink2.MAVLink_ping_message.crc_extra
    cls = telemetry.MAVLink_protocol_version_message
    fields = [(kind, name, length) for kind, name, length
              in zip(cls.fieldtypes, cls.ordered_fieldnames, cls.array_lengths)]
    assert crc_extra("PROTOCOL_VERSION", fields) == cls.crc_extra == 217


def test_available_modes_lists_the_modes_flown_and_one_by_index(served):
    _, peer = served
    result, after = peer.ask(REQUEST, 435, 0)
    assert result == ACCEPTED
    peer.wait_for(lambda m: len(of_type(peer.seen[after:], "AVAILABLE_MODES")) >= 9, "nine AVAILABLE_MODES",
                  start=after)
    modes = of_type(peer.seen[after:], "AVAILABLE_MODES")[:9]
    assert [m.mode_index for m in modes] == list(range(1, 10))
    assert {m.number_modes for m in modes} == {9}
    assert [m.mode_name for m in modes] == ["Takeoff", "Hold", "Mission", "Return", "Land", "Offboard",
                                            "Position", "Altitude", "Follow Me"]
    assert [m.standard_mode for m in modes] == [
        mavlink2.MAV_STANDARD_MODE_TAKEOFF, mavlink2.MAV_STANDARD_MODE_NON_STANDARD,
        mavlink2.MAV_STANDARD_MODE_MISSION, mavlink2.MAV_STANDARD_MODE_SAFE_RECOVERY,
        mavlink2.MAV_STANDARD_MODE_LAND, mavlink2.MAV_STANDARD_MODE_NON_STANDARD,
        mavlink2.MAV_STANDARD_MODE_POSITION_HOLD, mavlink2.MAV_STANDARD_MODE_ALTITUDE_HOLD,
        mavlink2.MAV_STANDARD_MODE_NON_STANDARD]
    assert [m.custom_mode for m in modes] == [custom_mode_of(mode) for mode in (
        Mode.TAKEOFF, Mode.LOITER, Mode.MISSION, Mode.RTL, Mode.LAND, Mode.OFFBOARD,
        Mode.POSCTL, Mode.ALTCTL, Mode.FOLLOW_TARGET)]
    result, after = peer.ask(REQUEST, 435, 3)
    assert result == ACCEPTED
    one = peer.wait_for(lambda m: m.get_type() == "AVAILABLE_MODES", "AVAILABLE_MODES 3", start=after)
    assert (one.mode_index, one.mode_name) == (3, "Mission")
    assert peer.ask(REQUEST, 435, 10)[0] == DENIED


def test_current_mode_streams_when_asked_and_follows_a_standard_mode_change(served):
    _, peer = served
    # Off by default (common-dialect stations cannot decode it); on when asked for.
    assert peer.ask(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 436, 2e6)[0] == ACCEPTED
    first = peer.wait_for(lambda m: m.get_type() == "CURRENT_MODE", "a CURRENT_MODE")
    assert (first.standard_mode, first.custom_mode) == (
        mavlink2.MAV_STANDARD_MODE_NON_STANDARD, custom_mode_of(Mode.LOITER))
    assert peer.ask(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == ACCEPTED
    result, after = peer.ask(mavlink2.MAV_CMD_DO_SET_STANDARD_MODE, mavlink2.MAV_STANDARD_MODE_TAKEOFF)
    assert result == ACCEPTED
    # CURRENT_MODE goes out on the change, not only at its 0.5 Hz.
    now = peer.wait_for(lambda m: m.get_type() == "CURRENT_MODE", "CURRENT_MODE after the change",
                        timeout_s=1.5, start=after - 1)
    assert (now.standard_mode, now.custom_mode) == (
        mavlink2.MAV_STANDARD_MODE_TAKEOFF, custom_mode_of(Mode.TAKEOFF))
    # POSITION_HOLD is POSCTL: DENIED without MANUAL_CONTROL (tests/test_manual_control.py);
    # a standard mode hexlink does not fly is FAILED.
    assert peer.ask(mavlink2.MAV_CMD_DO_SET_STANDARD_MODE, mavlink2.MAV_STANDARD_MODE_POSITION_HOLD)[0] == DENIED
    assert peer.ask(mavlink2.MAV_CMD_DO_SET_STANDARD_MODE, mavlink2.MAV_STANDARD_MODE_ORBIT)[0] == FAILED


def test_a_ping_request_is_answered_to_its_sender(served):
    _, peer = served
    peer.send(development.MAVLink_ping_message(123_456_789, 42, 0, 0))
    pong = peer.wait_for(lambda m: m.get_type() == "PING", "the answer to a PING")
    assert (pong.time_usec, pong.seq, pong.target_system, pong.target_component) == (123_456_789, 42, 255, 190)
    assert (pong.get_srcSystem(), pong.get_srcComponent()) == (1, 1)


# -- sans-IO ---------------------------------------------------------------------------------


class Rig:
    def __init__(self, kind="planar-hex") -> None:
        self.v = Vehicle(kind)
        self.wire = Wire()
        self.t = 0.0

    def send(self, msg):
        self.t += 0.01
        return self.wire.send(self.v, msg, self.t)

    def run(self, seconds, state=LANDED, thrusts=(0.0,) * 6):
        out = []
        for _ in range(round(seconds * 50)):
            self.t += 0.01
            out += self.wire.to_gcs(self.v.observe(state, list(thrusts), None, self.t))
            self.t += 0.01
            out += self.wire.to_gcs(self.v.tick(self.t))
        return out


def test_new_streams_run_at_px4_normal_mode_rates_and_can_be_rated():
    rig = Rig()
    out = rig.run(10.0)
    counts = {kind: len(of_type(out, kind)) for kind in ("VFR_HUD", "ALTITUDE", "SERVO_OUTPUT_RAW")}
    assert counts == pytest.approx({"VFR_HUD": 40, "ALTITUDE": 10, "SERVO_OUTPUT_RAW": 10}, abs=1)
    # CURRENT_MODE (the wire's common-dialect parser knows it only by number): off until
    # asked for, then at the rate asked for (PX4's 0.5 Hz here).
    assert of_type(out, "UNKNOWN_436") == []
    interval = mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL
    assert [a.result for a in of_type(rig.send(mavlink2.MAVLink_command_long_message(
        1, 1, interval, 0, 436, 2e6, 0, 0, 0, 0, 0)), "COMMAND_ACK")] == [ACCEPTED]
    assert abs(len(of_type(rig.run(10.0), "UNKNOWN_436")) - 5) <= 1
    for msg_id in (74, 141, 36, 436):
        assert [a.result for a in of_type(rig.send(mavlink2.MAVLink_command_long_message(
            1, 1, interval, 0, msg_id, -1, 0, 0, 0, 0, 0)), "COMMAND_ACK")] == [ACCEPTED]
    out = rig.run(3.0)
    assert not [m for m in out if m.get_type() in ("VFR_HUD", "ALTITUDE", "SERVO_OUTPUT_RAW", "UNKNOWN_436")]
    assert [a.result for a in of_type(rig.send(mavlink2.MAVLink_command_long_message(
        1, 1, interval, 0, 74, 1e5, 0, 0, 0, 0, 0)), "COMMAND_ACK")] == [ACCEPTED]
    assert 18 <= len(of_type(rig.run(2.0), "VFR_HUD")) <= 22


def test_reversible_rotors_are_normalised_minus_one_to_one_and_pwm_about_1500():
    rig = Rig("omni-hex")  # thrusts -6..6 N
    rig.send(mavlink2.MAVLink_command_long_message(1, 1, 400, 0, 1, 21196, 0, 0, 0, 0, 0))
    out = rig.run(1.1, thrusts=(-6.0, -3.0, 0.0, 3.0, 6.0, 9.0))
    status = of_type(out, "ACTUATOR_OUTPUT_STATUS")[-1]
    assert status.actuator[:6] == pytest.approx([-1.0, -0.5, 0.0, 0.5, 1.0, 1.0])
    raw = of_type(out, "SERVO_OUTPUT_RAW")[-1]
    assert [getattr(raw, f"servo{i}_raw") for i in range(1, 7)] == [1000, 1250, 1500, 1750, 2000, 2000]
    assert of_type(out, "VFR_HUD")[-1].throttle == round(100 * 4.0 / 6.0)


def test_motor_outputs_are_bounded_and_nan_is_off():
    planar, omni = MotorRange(0.0, 25.0), MotorRange(-6.0, 6.0)
    assert normalised_outputs([math.nan, math.inf, -math.inf, -1.0, 50.0], planar) == (0.0, 1.0, 0.0, 0.0, 1.0)
    assert normalised_outputs([math.nan, -math.inf, -12.0], omni) == (0.0, -1.0, -1.0)
    assert pwm_outputs((0.0, 1.0), planar, armed=False) == (900, 900)
    assert pwm_outputs((0.0, 0.25, 1.0), planar, armed=True) == (1000, 1250, 2000)
    assert throttle_percent(()) == 0 and throttle_percent((1.0, -1.0)) == 100
    with pytest.raises(ValueError, match="min < max"):
        MotorRange(1.0, 1.0)


def test_motor_outputs_before_the_first_control_step():
    rig = Rig()
    rig.t += 0.01
    rig.v.tick(rig.t)  # no observe yet: nothing to stream, zeros on request
    for msg_id, kind in ((375, "ACTUATOR_OUTPUT_STATUS"), (36, "SERVO_OUTPUT_RAW")):
        out = rig.send(mavlink2.MAVLink_command_long_message(1, 1, REQUEST, 0, msg_id, 0, 0, 0, 0, 0, 0))
        assert [a.result for a in of_type(out, "COMMAND_ACK")] == [ACCEPTED]
        assert len(of_type(out, kind)) == 1


def test_a_ping_that_is_an_answer_or_for_another_system_is_not_answered():
    rig = Rig()
    for target in ((255, 190), (7, 1)):
        out = rig.send(mavlink2.MAVLink_ping_message(1, 2, *target))
        assert of_type(out, "PING") == []
    assert of_type(rig.send(mavlink2.MAVLink_ping_message(1, 2, 0, 0)), "PING")[0].target_system == 255


def test_com_disarm_prflt_disarms_a_vehicle_armed_and_never_launched():
    with UdpVehicleServer(Vehicle("planar-hex"), state=LANDED) as server:
        peer = Peer(server.address)
        try:
            start = len(peer.seen)
            peer.send(development.MAVLink_param_set_message(1, 1, b"COM_DISARM_PRFLT", 1.0, 9))
            value = peer.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "COM_DISARM_PRFLT",
                                  "the PARAM_VALUE of COM_DISARM_PRFLT", start=start)
            assert value.param_value == 1.0
            assert peer.ask(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == ACCEPTED
            armed = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
            peer.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.base_mode & armed, "an armed HEARTBEAT")
            text = peer.wait_for(lambda m: m.get_type() == "STATUSTEXT" and "Not launched" in m.text,
                                 "the pre-flight disarm's STATUSTEXT")
            assert text.text == "Not launched in 1 s: disarmed"
            at = peer.seen.index(text)
            peer.wait_for(lambda m: m.get_type() == "HEARTBEAT" and not m.base_mode & armed,
                          "a disarmed HEARTBEAT", start=at)
        finally:
            peer.close()
