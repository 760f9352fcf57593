"""OFFBOARD and guided control (issue 15 item 1): the switch rule, the loss failsafe, the
setpoints' type_mask and frames, the targets reported, the retarget that keeps the
controller's memory, DO_REPOSITION / DO_CHANGE_SPEED / DO_ORBIT, and hypothesis
properties of every new handler.

Protocol rules run over a real pymavlink peer on UDP (tests/udp_vehicle_server.py); the
timing edges and decoding run sans-IO with the time fed in (tests/test_vehicle.py's Rig,
every message through pymavlink's packer and parser); closed-loop flights run the real
plant, companion core and vehicle in one process (tests/offboard_rig.py). MAVSDK's own
plugins are probes of tests/mavsdk_plugins.py (run by tests/test_mavsdk_plugins.py).
"""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from offboard_rig import LoopRig, local_ned
from pymavlink.dialects.v20 import common as mavlink2
from sitl_helpers import wait_until
from test_px4_telemetry import Peer
from test_vehicle import ACCEPTED, AIR, ARM, Rig, cmd, cmd_int, of_type, texts
from udp_vehicle_server import UdpVehicleServer, state_at

from hexlink.airframe import load_airframe
from hexlink.controllers import make_controller, plan_memory, retarget
from hexlink.flight_plan import PlanKind, Waypoint
from hexlink.geometry import ned_to_geodetic
from hexlink.vehicle import DEFAULT_HOME, Mode, Vehicle, custom_mode_of
from hexlink.vehicle.offboard import loss_mode
from hexlink.vehicle.setpoints import LEASH_M

DENIED = mavlink2.MAV_RESULT_DENIED
OFFBOARD_CUSTOM = 6 << 16
SET_MODE = mavlink2.MAV_CMD_DO_SET_MODE
NAN = math.nan


def offboard_cmd():
    return cmd(SET_MODE, 1, 6, 0)


def in_air_armed(kind="planar-hex", state=AIR):
    rig = Rig(kind)
    rig.observe(state)
    assert rig.result(cmd(ARM, 1)) == ACCEPTED
    return rig


def global_int(lat=NAN, lon=NAN, alt=NAN, vx=NAN, vy=NAN, vz=NAN, yaw=NAN, frame=6):
    fields = (lat, lon, alt, vx, vy, vz, NAN, NAN, NAN)
    mask = sum(1 << i for i, v in enumerate(fields) if math.isnan(v)) | (1 << 11)
    mask |= (1 << 10) if math.isnan(yaw) else 0
    z = [0.0 if math.isnan(v) else v for v in fields]
    return mavlink2.MAVLink_set_position_target_global_int_message(
        0, 1, 1, frame, mask, round(z[0] * 1e7), round(z[1] * 1e7), z[2], *z[3:], 0.0 if math.isnan(yaw) else yaw, 0.0)


def attitude_target(q, mask=0):
    return mavlink2.MAVLink_set_attitude_target_message(0, 1, 1, mask, q, 0.0, 0.0, 0.0, 0.5)


def target(rig):
    wps = rig.v.plan.waypoints
    assert rig.v.plan.kind == PlanKind.OFFBOARD and len(wps) == 1
    return wps[0]


# -- modes -----------------------------------------------------------------------------------


def test_offboard_is_px4_main_mode_6_in_heartbeat_and_available_modes():
    assert custom_mode_of(Mode.OFFBOARD) == OFFBOARD_CUSTOM == 0x00060000
    rig = in_air_armed()
    rig.send(local_ned(1.0, 2.0, -10.0))
    assert rig.result(offboard_cmd()) == ACCEPTED
    assert rig.v.mode == Mode.OFFBOARD
    beat = of_type(rig.tick(), "HEARTBEAT")[-1]
    assert beat.custom_mode == OFFBOARD_CUSTOM and beat.base_mode & 1


# -- the switch rule (sans-IO: the time is ours) ---------------------------------------------


def test_switch_refused_without_a_stream_and_with_a_stale_one_saying_why():
    rig = in_air_armed()
    replies = rig.send(offboard_cmd())
    assert of_type(replies, "COMMAND_ACK")[0].result == DENIED
    assert any("no setpoint stream" in t for t in texts(replies))
    rig.send(local_ned(0.0, 0.0, -10.0))
    rig.run(0.6, AIR)  # 0.6 s of silence: older than a 2 Hz stream's period
    replies = rig.send(offboard_cmd())
    assert of_type(replies, "COMMAND_ACK")[0].result == DENIED
    assert any("old; stream at 2 Hz" in t for t in texts(replies))
    assert rig.v.mode == Mode.LOITER
    rig.send(local_ned(0.0, 0.0, -10.0))
    assert rig.result(offboard_cmd()) == ACCEPTED


def test_an_ignored_setpoint_is_not_the_stream():
    rig = in_air_armed()
    replies = rig.send(mavlink2.MAVLink_set_position_target_local_ned_message(  # x used and NaN
        0, 1, 1, 1, 0b110111111000, NAN, 0.0, -10.0, 0, 0, 0, 0, 0, 0, 0, 0))
    assert any("SET_POSITION_TARGET_LOCAL_NED ignored" in t for t in texts(replies))
    assert of_type(rig.send(offboard_cmd()), "COMMAND_ACK")[0].result == DENIED


@pytest.mark.parametrize(("code", "mode"), [(0, Mode.RTL), (3, Mode.RTL), (4, Mode.LAND), (5, Mode.LOITER)])
def test_loss_failsafe_after_com_of_loss_t_takes_com_obl_rc_act(code, mode):
    rig = in_air_armed()
    rig.v.params.set("COM_OBL_RC_ACT", float(code))
    rig.send(local_ned(0.0, 0.0, -10.0))
    assert rig.result(offboard_cmd()) == ACCEPTED
    out = rig.run(0.9, AIR)  # under COM_OF_LOSS_T (1 s): still offboard
    assert rig.v.mode == Mode.OFFBOARD and not any("lost" in t for t in texts(out))
    out = rig.run(0.3, AIR)
    assert rig.v.mode == mode
    assert sum("Offboard setpoints lost for 1 s" in t for t in texts(out)) == 1


class _TwoClocks:
    """The pair's two clocks, fed in: sim time runs ``factor`` times the ground-station
    (wall) clock, as at ``--speed F`` or in lockstep; messages cross pymavlink's codec."""

    def __init__(self, factor: float, wall_s: float):
        from udp_vehicle_server import Wire

        self.v, self.wire, self.factor = Vehicle("planar-hex"), Wire(), factor
        self.wall = wall_s  # the pair has been up that long
        self.v.observe(AIR, [9.8] * 6, None, self.sim, gcs_s=self.wall)
        assert self.send(cmd(ARM, 1)) == [ACCEPTED]

    @property
    def sim(self) -> float:
        return self.wall * self.factor

    def send(self, msg) -> list[int]:
        self.wall += 0.01
        replies = self.wire.to_gcs(self.v.handle(self.wire.to_vehicle(msg), self.sim, gcs_s=self.wall))
        return [m.result for m in of_type(replies, "COMMAND_ACK")]

    def wait(self, wall_s: float, stream_hz: float = 0.0) -> None:
        """``wall_s`` of wall time in 20 ms ticks, streaming setpoints at ``stream_hz`` (wall)."""
        end, next_setpoint = self.wall + wall_s, self.wall
        while self.wall < end - 1e-9:
            self.wall += 0.02
            self.v.observe(AIR, [9.8] * 6, None, self.sim, gcs_s=self.wall)
            self.v.tick(self.sim, gcs_s=self.wall)
            if stream_hz and self.wall >= next_setpoint:
                next_setpoint += 1.0 / stream_hz
                self.send(local_ned(0.0, 0.0, -10.0))


@pytest.mark.parametrize("factor", [5.0, 0.3])
def test_the_stream_is_timed_on_the_ground_station_clock(factor):
    """At --speed 5 (sim ahead of the wall clock) COM_OF_LOSS_T of a station's silence is a
    loss; in a pair slower than real time (sim behind) a 20 Hz stream is never lost and
    always switches: the stream is the station's, timed by its clock (README, "Time")."""
    rig = _TwoClocks(factor, wall_s=20.0)
    rig.wait(2.0, stream_hz=20.0)
    assert rig.send(offboard_cmd()) == [ACCEPTED]
    rig.wait(3.0, stream_hz=20.0)
    assert rig.v.mode == Mode.OFFBOARD  # streaming: never lost, whatever the sim time did
    rig.wait(0.9)
    assert rig.v.mode == Mode.OFFBOARD  # 0.9 s of the station's silence: under COM_OF_LOSS_T
    rig.wait(0.3)
    assert rig.v.mode == Mode.RTL


def test_loss_action_codes_follow_px4_without_manual_control():
    assert [loss_mode(c) for c in range(8)] == ["return"] * 4 + ["land", "hold", "disarm", "disarm"]
    assert loss_mode(math.nan) == "return"


def test_disarm_on_loss_and_a_disarmed_vehicle_just_holds():
    rig = in_air_armed()
    rig.v.params.set("COM_OBL_RC_ACT", 7.0)
    rig.send(local_ned(0.0, 0.0, -10.0))
    assert rig.result(offboard_cmd()) == ACCEPTED
    rig.run(1.2, AIR)
    assert not rig.v.armed and rig.v.mode == Mode.LOITER


# -- type_mask and frames --------------------------------------------------------------------


def test_position_only_velocity_only_and_feed_forward():
    rig = in_air_armed()
    rig.send(local_ned(3.0, 4.0, -8.0, yaw=1.0))
    assert rig.result(offboard_cmd()) == ACCEPTED
    wp = target(rig)
    assert wp.position_ned_m == pytest.approx((3.0, 4.0, -8.0)) and wp.yaw_rad == pytest.approx(1.0)
    # Velocity only: the carrot starts where the target was and moves at 1 m/s north (the
    # vehicle near it, within the leash).
    near = state_at((0.5, 0.0, -10.0))
    rig.send(local_ned(0.5, 0.0, -10.0))
    rig.observe(near)
    rig.send(local_ned(vx=1.0, vy=0.0, vz=0.0))
    start = rig.t
    rig.run(0.5, near)
    wp = target(rig)
    assert wp.position_ned_m[0] == pytest.approx(0.5 + (rig.t - start), abs=0.1)  # moved in 5 cm steps
    assert wp.position_ned_m[1:] == pytest.approx((0.0, -10.0))
    # Position + velocity: at the position when sent, moving on with the velocity.
    rig.send(local_ned(0.0, 0.0, -9.0, 0.0, 2.0, 0.0))
    start = rig.t
    rig.run(0.3, AIR)
    assert target(rig).position_ned_m[1] == pytest.approx(2.0 * (rig.t - start), abs=0.1)


def test_an_axis_not_set_holds_and_yaw_rate_turns_the_heading():
    rig = in_air_armed()
    rig.send(local_ned(2.0, NAN, NAN, yaw=0.0))  # north only: east and down hold (0, -10)
    assert rig.result(offboard_cmd()) == ACCEPTED
    assert target(rig).position_ned_m == pytest.approx((2.0, 0.0, -10.0))
    rig.send(local_ned(2.0, 0.0, -10.0, yaw_rate=0.5))
    start = rig.t
    rig.run(0.5, AIR)
    assert target(rig).yaw_rad == pytest.approx(0.5 * (rig.t - start), abs=0.03)


def test_body_ned_velocity_turns_with_the_heading_and_ignores_positions():
    heading_east = state_at((0.0, 0.0, -10.0), yaw=math.radians(90.0))
    rig = in_air_armed(state=heading_east)
    rig.send(local_ned(vx=1.0, vy=0.0, vz=0.0, frame=mavlink2.MAV_FRAME_BODY_NED))
    assert rig.result(offboard_cmd()) == ACCEPTED
    start = rig.t
    rig.run(0.5, heading_east)
    n, e, _ = target(rig).position_ned_m
    assert n == pytest.approx(0.0, abs=1e-6) and e == pytest.approx(rig.t - start, abs=0.06)
    replies = rig.send(local_ned(5.0, 5.0, -5.0, frame=mavlink2.MAV_FRAME_BODY_NED))
    assert any("uses no field" in t for t in texts(replies))


def test_body_offset_and_local_offset_frames_are_offsets_from_the_vehicle():
    heading_east = state_at((1.0, 2.0, -10.0), yaw=math.radians(90.0))
    rig = in_air_armed(state=heading_east)
    rig.send(local_ned(3.0, 0.0, 0.0, frame=mavlink2.MAV_FRAME_BODY_OFFSET_NED))
    assert rig.result(offboard_cmd()) == ACCEPTED
    assert target(rig).position_ned_m == pytest.approx((1.0, 5.0, -10.0))
    rig.send(local_ned(3.0, 0.0, 0.0, frame=mavlink2.MAV_FRAME_LOCAL_OFFSET_NED))
    rig.observe(heading_east)
    assert target(rig).position_ned_m == pytest.approx((4.0, 2.0, -10.0))


def test_global_int_relative_and_amsl_frames():
    rig = in_air_armed()
    lat, lon, _ = ned_to_geodetic(10.0, -5.0, 0.0, DEFAULT_HOME)
    rig.send(global_int(lat, lon, 7.0, frame=mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT))
    assert rig.result(offboard_cmd()) == ACCEPTED
    assert target(rig).position_ned_m == pytest.approx((10.0, -5.0, -7.0), abs=0.02)
    rig.send(global_int(lat, lon, DEFAULT_HOME[2] + 3.0, frame=mavlink2.MAV_FRAME_GLOBAL_INT))
    rig.observe(AIR)
    assert target(rig).position_ned_m == pytest.approx((10.0, -5.0, -3.0), abs=0.02)
    replies = rig.send(global_int(lat, lon, 3.0, frame=mavlink2.MAV_FRAME_LOCAL_NED))
    assert any("GLOBAL_INT" in t for t in texts(replies))


def test_integrated_carrot_keeps_its_leash_and_stays_above_ground():
    rig = in_air_armed()
    rig.send(local_ned(vx=0.0, vy=0.0, vz=3.0))  # down at 3 m/s, the vehicle staying at 10 m
    assert rig.result(offboard_cmd()) == ACCEPTED
    rig.run(0.9, AIR)
    assert target(rig).position_ned_m[2] == pytest.approx(-10.0 + LEASH_M, abs=0.06)  # moved by 5 cm steps
    rig.send(local_ned(0.0, 0.0, 5.0))
    rig.observe(AIR)
    assert target(rig).position_ned_m[2] == 0.0


def test_attitude_targets_fly_on_the_omni_and_are_refused_on_the_planar():
    q = (math.cos(0.2), math.sin(0.2), 0.0, 0.0)  # 0.4 rad of roll
    planar = in_air_armed()
    replies = planar.send(attitude_target(q))
    assert any("not attitudes" in t for t in texts(replies))
    omni = in_air_armed("omni-hex")
    omni.send(local_ned(1.0, 1.0, -10.0, yaw=0.0))
    assert omni.result(offboard_cmd()) == ACCEPTED
    omni.send(attitude_target(q))
    omni.observe(AIR)
    wp = target(omni)
    assert wp.position_ned_m == pytest.approx((1.0, 1.0, -10.0)) and wp.roll_rad == pytest.approx(0.4)
    replies = omni.send(attitude_target(q, mask=0b10000000))
    assert any("body-rate" in t for t in texts(replies))
    replies = omni.send(attitude_target((0.0, 0.0, 0.0, 0.0)), dt=6.0)  # one reason per 5 s
    assert any("not a rotation" in t for t in texts(replies))


def test_repeats_of_the_same_setpoint_do_not_make_new_plans():
    rig = in_air_armed()
    rig.send(local_ned(1.0, 0.0, -10.0))
    assert rig.result(offboard_cmd()) == ACCEPTED
    epoch = rig.v.plan.epoch
    for _ in range(20):
        rig.send(local_ned(1.0, 0.0, -10.0), dt=0.05)
        rig.observe(AIR)
    assert rig.v.plan.epoch == epoch
    rig.send(local_ned(1.2, 0.0, -10.0))
    assert rig.v.plan.epoch == epoch + 1


# -- the targets reported, over UDP ----------------------------------------------------------


def test_over_udp_switch_refused_then_accepted_targets_reported_and_loss_returns():
    with UdpVehicleServer(Vehicle("planar-hex"), state=AIR) as server:
        peer = Peer(server.address)
        try:
            wait_until(lambda: peer.ask(ARM, 1)[0] == ACCEPTED, 5.0, "arming (once the state is in)")
            result, after = peer.ask(SET_MODE, 1, 6, 0)
            assert result == DENIED
            peer.wait_for(lambda m: m.get_type() == "STATUSTEXT" and "no setpoint stream" in m.text,
                          "the reason of the refusal", start=after)
            sp = local_ned(4.0, -3.0, -12.0, 0.5, 0.0, 0.0, yaw=0.3)
            peer.send(sp)
            result, after = peer.ask(SET_MODE, 1, 6, 0)
            assert result == ACCEPTED
            peer.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == OFFBOARD_CUSTOM,
                          "OFFBOARD in HEARTBEAT", start=after)

            def streamed(m):
                if m.get_type() == "POSITION_TARGET_LOCAL_NED":
                    peer.send(sp)  # keep the stream alive while looking
                return m.get_type() == "POSITION_TARGET_LOCAL_NED"

            local = peer.wait_for(streamed, "POSITION_TARGET_LOCAL_NED", start=after)
            assert local.coordinate_frame == mavlink2.MAV_FRAME_LOCAL_NED
            assert (local.vx, local.yaw) == pytest.approx((0.5, 0.3))
            assert local.y == pytest.approx(-3.0) and local.z == pytest.approx(-12.0)
            glob = peer.wait_for(lambda m: m.get_type() == "POSITION_TARGET_GLOBAL_INT",
                                 "POSITION_TARGET_GLOBAL_INT", start=after)
            assert glob.alt == pytest.approx(DEFAULT_HOME[2] + 12.0, abs=1e-3)
            # The stream stops: COM_OF_LOSS_T later, the failsafe returns.
            lost = peer.wait_for(lambda m: m.get_type() == "STATUSTEXT" and "setpoints lost" in m.text,
                                 "the offboard loss failsafe", timeout_s=5.0, start=after)
            start = peer.seen.index(lost)
            peer.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == custom_mode_of(Mode.RTL),
                          "AUTO.RTL after the loss", start=start)
        finally:
            peer.close()


# -- the controllers: a moving target is retargeted, not rebuilt -----------------------------


@pytest.mark.parametrize(("airframe", "name"), [("planar-hex", "path"), ("planar-hex", "lelkov"),
                                                ("omni-hex", "lyapunov"), ("omni-hex", "lyapunov-di")])
def test_retarget_keeps_the_memory_and_changes_only_the_target(airframe, name):
    model = load_airframe(airframe)
    state = state_at((0.0, 0.0, -5.0), velocity=(1.0, 0.0, 0.0))
    controller = make_controller(model, name, state.position_ned_m, [Waypoint((1.0, 0.0, -5.0))], 0.004)
    memory = plan_memory(controller, state)
    for _ in range(50):
        _, memory, _ = controller.step(state, memory)
    again = retarget(controller, memory, Waypoint((2.0, 0.5, -5.0), yaw_rad=0.2), state)
    twice = retarget(controller, memory, Waypoint((2.0, 0.5, -5.0), yaw_rad=0.2), state)
    new, kept = again
    assert new.route.vertices[-1] == (2.0, 0.5, -5.0)
    assert new.step(state, kept)[0] == twice[0].step(state, twice[1])[0]  # pure
    if name == "path":
        assert kept.guidance.p_ref == memory.guidance.p_ref and kept.guidance.v_ref == memory.guidance.v_ref
        assert kept.guidance.integral == memory.guidance.integral and not kept.guidance.done
    elif name == "lyapunov-di":
        assert kept.observer == memory.observer


@pytest.mark.parametrize(("airframe", "controller"), [("planar-hex", "path"), ("omni-hex", "lyapunov-di")])
def test_a_moving_setpoint_is_retargeted_at_1_m_s_and_replays_the_same(tmp_path, airframe, controller):
    from hexlink.replay import replay
    from hexlink.tlog import TlogWriter

    path = tmp_path / "offboard.tlog"
    with TlogWriter(path) as log:
        rig = LoopRig(airframe, controller, log=log)
        _fly_north_at_1_m_s(rig)
    result = replay(path)
    assert result.first_divergence is None and result.steps > 300
    assert result.max_abs_control_diff < 1e-6  # float32 on the wire: replay is that exact


def _fly_north_at_1_m_s(rig):
    rig.take_off(5.0)
    last = [-1.0]

    def stream(r):
        if r.now_s - last[0] >= 0.05 - 1e-9:
            last[0] = r.now_s
            r.send(local_ned(vx=1.0, vy=0.0, vz=0.0, yaw=0.0))

    rig.run(0.2, stream)
    rebuilds = rig.core.rebuilds
    rig.send(mavlink2.MAVLink_command_long_message(1, 1, SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0))
    assert rig.vehicle.mode == Mode.OFFBOARD
    rig.run(2.0, stream)
    slowest = [math.inf]

    def watch(r):
        stream(r)
        guidance = getattr(r.core.slot.memory, "guidance", None)
        if guidance is not None and hasattr(guidance, "v_ref"):
            slowest[0] = min(slowest[0], guidance.v_ref[0])

    rig.run(4.0, watch)
    assert rig.core.rebuilds > rebuilds + 50  # new OFFBOARD epochs at the stream's rate...
    if rig.airframe.kind == "planar-hex":  # ...each a retarget: the reference never restarts from rest
        assert slowest[0] > 0.8
    velocity = rig.state.velocity_ned_mps
    assert velocity[0] == pytest.approx(1.0, abs=0.1) and abs(velocity[1]) < 0.1


# -- guided commands -------------------------------------------------------------------------


def global_cmd(command, north, east, up, p1=0.0, p2=0.0, p3=0.0, p4=NAN, frame=mavlink2.MAV_FRAME_GLOBAL_INT):
    """COMMAND_INT at a point (NED about home; AMSL altitude in frame GLOBAL_INT)."""
    lat, lon, alt = ned_to_geodetic(north, east, -up, DEFAULT_HOME)
    return cmd_int(command, frame, (p1, p2, p3, p4), round(lat * 1e7), round(lon * 1e7), alt)


def reposition(rig, north, east, up, speed=-1.0, flags=1, yaw=NAN):
    return rig.send(global_cmd(mavlink2.MAV_CMD_DO_REPOSITION, north, east, up, speed, flags, 0.0, yaw))


def test_reposition_flies_there_in_loiter_at_the_speed_then_holds():
    rig = in_air_armed()
    replies = reposition(rig, 20.0, 0.0, 10.0, speed=4.0, yaw=90.0)
    assert of_type(replies, "COMMAND_ACK")[0].result == ACCEPTED
    assert rig.v.mode == Mode.LOITER and rig.v.plan.kind == PlanKind.HOLD
    wp = rig.v.plan.waypoints[-1]
    assert wp.position_ned_m == pytest.approx((20.0, 0.0, -10.0), abs=0.01)
    assert wp.speed_mps == 4.0 and wp.yaw_rad == pytest.approx(math.pi / 2)
    replies = rig.send(cmd(mavlink2.MAV_CMD_DO_CHANGE_SPEED, 1, 2.0, -1))
    assert of_type(replies, "COMMAND_ACK")[0].result == ACCEPTED
    assert rig.v.plan.waypoints[-1].speed_mps == 2.0


def test_reposition_refusals_say_why():
    landed = Rig()
    landed.observe()
    assert landed.result(cmd(ARM, 1)) == ACCEPTED
    replies = reposition(landed, 5.0, 0.0, 5.0)
    assert of_type(replies, "COMMAND_ACK")[0].result == DENIED
    assert any("on the ground" in t for t in texts(replies))
    rig = in_air_armed()
    replies = reposition(rig, 5000.0, 0.0, 5.0)
    assert any("MIS_DIST_1WP" in t for t in texts(replies))
    replies = reposition(rig, 5.0, 0.0, 500.0)
    assert any("MIS_MAX_ALT" in t for t in texts(replies))


def test_change_speed_in_a_mission_replans_its_horizontal_legs():
    from test_vehicle import MISSION, mode_cmd
    from test_vehicle import wp as item

    rig = Rig()
    rig.observe()
    rig.upload([item(10.0, 0.0, -5.0), item(20.0, 0.0, -5.0)])
    assert rig.result(cmd(ARM, 1)) == ACCEPTED
    assert rig.result(mode_cmd(MISSION)) == ACCEPTED
    epoch = rig.v.plan.epoch
    assert rig.result(cmd(mavlink2.MAV_CMD_DO_CHANGE_SPEED, 1, 1.5, -1)) == ACCEPTED
    assert rig.v.plan.epoch == epoch + 1
    horizontal = [w for w in rig.v.plan.waypoints if w.position_ned_m[2] == rig.v.plan.waypoints[-1].position_ned_m[2]]
    assert horizontal and all(w.speed_mps is not None and w.speed_mps <= 1.5 for w in horizontal)
    assert rig.result(cmd(mavlink2.MAV_CMD_DO_CHANGE_SPEED, 1, 50.0, -1)) == DENIED


def test_orbit_is_a_polygon_about_the_point_at_the_radius():
    rig = in_air_armed()
    replies = rig.send(global_cmd(mavlink2.MAV_CMD_DO_ORBIT, 0.0, 0.0, 10.0, 5.0, 2.0, 0.0, 1.0))
    assert of_type(replies, "COMMAND_ACK")[0].result == ACCEPTED
    wps = rig.v.plan.waypoints
    assert rig.v.mode == Mode.LOITER and len(wps) > 24
    assert all(math.hypot(*w.position_ned_m[:2]) == pytest.approx(5.0) for w in wps)
    assert all(w.position_ned_m[2] == pytest.approx(-10.0) for w in wps)
    # Clockwise from above (radius > 0): east of north, i.e. the angle increases.
    a0, a1 = (math.atan2(w.position_ned_m[1], w.position_ned_m[0]) for w in wps[:2])
    assert math.remainder(a1 - a0, 2 * math.pi) > 0
    # Heading to the centre.
    w = wps[3]
    assert math.remainder(w.yaw_rad - math.atan2(-w.position_ned_m[1], -w.position_ned_m[0]), 2 * math.pi) \
        == pytest.approx(0.0, abs=1e-9)
    assert rig.result(global_cmd(mavlink2.MAV_CMD_DO_ORBIT, 0.0, 0.0, 10.0, 0.2, 2.0, 0.0, 1.0)) == DENIED


def test_hold_during_an_orbit_ends_it_where_the_vehicle_is():
    """MAVSDK's hold() is DO_SET_MODE AUTO.LOITER: on PX4 it leaves ORBIT (a mode of its own)
    and holds; here the orbit is flown in AUTO.LOITER, and the same request must stop it."""
    from test_vehicle import LOITER, mode_cmd

    rig = in_air_armed()
    orbit = global_cmd(mavlink2.MAV_CMD_DO_ORBIT, 6.0, 0.0, 10.0, 5.0, 2.0, 0.0, 1.0)
    assert rig.result(orbit) == ACCEPTED and len(rig.v.plan.waypoints) > 24
    assert rig.result(mode_cmd(LOITER)) == ACCEPTED
    assert rig.v.mode == Mode.LOITER and rig.v.plan.kind == PlanKind.HOLD
    (hold,) = rig.v.plan.waypoints
    assert hold.position_ned_m == pytest.approx((0.0, 0.0, -10.0))  # AIR's position, not the circle
    epoch = rig.v.plan.epoch
    assert rig.result(mode_cmd(LOITER)) == ACCEPTED  # holding already: nothing changes
    assert rig.v.plan.epoch == epoch


# -- properties: never raises, never wedges, never flies a NaN -------------------------------

_floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32),
                    st.sampled_from([NAN, math.inf, -math.inf, 0.0, 1e30]))
_masks = st.integers(0, 0xFFFF)
_frames = st.integers(0, 25)


def _finite_plan(v):
    for w in v.plan.waypoints:
        assert all(math.isfinite(c) for c in w.position_ned_m)
        assert w.yaw_rad is None or math.isfinite(w.yaw_rad)
        assert math.isfinite(w.roll_rad) and math.isfinite(w.pitch_rad)


def _offboard_rig(kind):
    rig = in_air_armed(kind)
    rig.send(local_ned(0.0, 0.0, -10.0))
    assert rig.result(offboard_cmd()) == ACCEPTED
    return rig


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["planar-hex", "omni-hex"]), _frames, _masks, st.lists(_floats, min_size=11, max_size=11))
def test_local_ned_setpoints_never_raise_wedge_or_fly_nan(kind, frame, mask, f):
    rig = _offboard_rig(kind)
    rig.send(mavlink2.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, mask, *f))
    rig.run(0.1, AIR)
    _finite_plan(rig.v)
    rig.send(local_ned(1.0, 0.0, -10.0))  # not wedged: a good setpoint still moves the target
    rig.observe(AIR)
    assert target(rig).position_ned_m == pytest.approx((1.0, 0.0, -10.0))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_frames, _masks, st.integers(-2**31, 2**31 - 1), st.integers(-2**31, 2**31 - 1),
       st.lists(_floats, min_size=9, max_size=9))
def test_global_int_setpoints_never_raise_wedge_or_fly_nan(frame, mask, lat, lon, f):
    rig = _offboard_rig("planar-hex")
    rig.send(mavlink2.MAVLink_set_position_target_global_int_message(0, 1, 1, frame, mask, lat, lon, *f))
    rig.run(0.1, AIR)
    _finite_plan(rig.v)
    assert rig.v.mode == Mode.OFFBOARD


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["planar-hex", "omni-hex"]), st.integers(0, 255), st.lists(_floats, min_size=4, max_size=4),
       st.lists(_floats, min_size=4, max_size=4))
def test_attitude_targets_never_raise_wedge_or_fly_nan(kind, mask, q, rest):
    rig = _offboard_rig(kind)
    rig.send(mavlink2.MAVLink_set_attitude_target_message(0, 1, 1, mask, q, *rest))
    rig.run(0.1, AIR)
    _finite_plan(rig.v)


_commands = st.sampled_from([mavlink2.MAV_CMD_DO_REPOSITION, mavlink2.MAV_CMD_DO_CHANGE_SPEED,
                             mavlink2.MAV_CMD_DO_ORBIT])


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_commands, st.lists(_floats, min_size=7, max_size=7), st.booleans(), _frames)
def test_guided_commands_never_raise_and_always_answer(command, p, as_int, frame):
    rig = in_air_armed()
    if as_int:
        x = int(p[4]) if math.isfinite(p[4]) and abs(p[4]) < 2**31 else 0
        y = int(p[5]) if math.isfinite(p[5]) and abs(p[5]) < 2**31 else 0
        msg = mavlink2.MAVLink_command_int_message(1, 1, frame, command, 0, 0, *p[:4], x, y, p[6])
    else:
        msg = cmd(command, *p)
    replies = rig.send(msg)
    assert len(of_type(replies, "COMMAND_ACK")) == 1
    rig.run(0.05, AIR)
    _finite_plan(rig.v)
    for w in rig.v.plan.waypoints:
        assert w.speed_mps is None or (math.isfinite(w.speed_mps) and w.speed_mps > 0)
