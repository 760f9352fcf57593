"""POSCTL and ALTCTL from MANUAL_CONTROL (issue 15 item 5), sans-IO: the stick mapping
(PX4's dead zone and expo), the commands, the carrot they move, the switch rule, the loss
failsafe, the ground, the modes' encoding, and hypothesis properties of MANUAL_CONTROL.

The time is fed in (tests/test_vehicle.py's Rig: every message through pymavlink's packer
and parser); flights over UDP against the SITL pair are in tests/test_manual_sitl.py,
MAVSDK's ManualControl plugin in tests/test_mavsdk_manual.py.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2
from test_vehicle import ACCEPTED, AIR, ARM, DENIED, Rig, cmd, of_type, texts
from udp_vehicle_server import LANDED, state_at

from hexlink.flight_plan import PlanKind
from hexlink.vehicle import Mode, custom_mode_of, mode_of_custom
from hexlink.vehicle.manual import rc_loss_action
from hexlink.vehicle.sticks import (
    ALTITUDE_COAST,
    BRAKE_MPS2,
    LEASH_M,
    OMNI_LAG_S,
    STOP_LEAD_M,
    STOP_RAMP_S,
    ManualCarrot,
    ManualCommand,
    StickSettings,
    altitude_command,
    expo_deadzone,
    position_command,
    sticks_of,
)

SET_MODE = mavlink2.MAV_CMD_DO_SET_MODE
POSCTL, ALTCTL = (1, 3, 0), (1, 2, 0)
UNIT = StickSettings(expo_xy=0.0, expo_z=0.0, expo_yaw=0.0, deadzone=0.0)  # linear sticks


def stick(x=0, y=0, z=500, r=0, target=1):
    return mavlink2.MAVLink_manual_control_message(target, x, y, z, r, 0)


def flying(kind="planar-hex", mode=POSCTL, state=AIR, sticks=(0, 0, 500, 0)):
    """Armed in the air, in ``mode`` with the sticks given."""
    rig = Rig(kind)
    rig.observe(state)
    assert rig.result(cmd(ARM, 1)) == ACCEPTED
    rig.send(stick(*sticks))
    assert rig.result(cmd(SET_MODE, *mode)) == ACCEPTED
    return rig


def fly(rig, seconds, sticks, state=AIR, rate_hz=50.0):
    """Stream ``sticks`` at ``rate_hz`` with a state after each; the replies."""
    out = []
    for _ in range(round(seconds * rate_hz)):
        out += rig.send(stick(*sticks), dt=0.5 / rate_hz)
        out += rig.observe(state, dt=0.5 / rate_hz)
    return out


def target(rig):
    plan = rig.v.plan
    assert plan.kind == PlanKind.OFFBOARD and len(plan.waypoints) == 1, plan
    return plan.waypoints[0]


# -- the sticks ------------------------------------------------------------------------------


def test_axes_are_scaled_as_mavsdk_sends_them_and_unused_axes_are_centred():
    assert sticks_of(1000, -500, 1000, 250) == (1.0, -0.5, 1.0, 0.25)
    assert sticks_of(0, 0, 500, 0) == (0.0, 0.0, 0.0, 0.0)  # MAVSDK's z 0.5: no climb
    assert sticks_of(0, 0, 0, 0).throttle == -1.0
    assert sticks_of(32767, 32767, 32767, 32767) == (0.0, 0.0, 0.0, 0.0)  # INT16_MAX: not in use
    assert sticks_of(-32000, 5000, -7, 2000) == (-1.0, 1.0, -1.0, 1.0)  # clamped


def test_dead_zone_and_expo_are_px4s():
    assert expo_deadzone(0.1, 0.6, 0.1) == 0.0 and expo_deadzone(-0.05, 0.6, 0.1) == 0.0
    assert expo_deadzone(1.0, 0.6, 0.1) == pytest.approx(1.0)
    assert expo_deadzone(-1.0, 0.6, 0.1) == pytest.approx(-1.0)
    s = (0.55 - 0.1) / 0.9  # the travel beyond the dead zone, rescaled
    assert expo_deadzone(0.55, 0.6, 0.1) == pytest.approx(0.4 * s + 0.6 * s ** 3)
    assert expo_deadzone(0.5, 0.0, 0.0) == 0.5  # linear without either
    assert expo_deadzone(math.nan, 0.6, 0.1) == 0.0 and expo_deadzone(math.inf, 0.6, 0.1) == 0.0


def test_position_command_speeds_rates_and_heading_frame():
    full = sticks_of(1000, 0, 1000, 1000)
    c = position_command(full, 0.0, UNIT)
    assert c.horizontal_ne == pytest.approx((10.0, 0.0)) and not c.acceleration
    assert c.down_mps == pytest.approx(-3.0)  # MPC_Z_VEL_MAX_UP
    assert c.yaw_rate_radps == pytest.approx(math.radians(150.0))  # MPC_MAN_Y_MAX
    assert position_command(sticks_of(0, 0, 0, 0), 0.0, UNIT).down_mps == pytest.approx(1.5)  # _DN
    east = position_command(sticks_of(1000, 0, 500, 0), math.pi / 2, UNIT)  # forward, heading east
    assert east.horizontal_ne == pytest.approx((0.0, 10.0), abs=1e-9)
    corner = position_command(sticks_of(1000, 1000, 500, 0), 0.0, UNIT)  # the unit circle
    assert math.hypot(*corner.horizontal_ne) == pytest.approx(10.0)


def test_altitude_command_is_the_tilts_acceleration():
    c = altitude_command(sticks_of(0, 1000, 500, 0), 0.0, UNIT)  # full right
    assert c.acceleration and c.horizontal_ne[0] == pytest.approx(0.0, abs=1e-9)
    assert c.horizontal_ne[1] == pytest.approx(9.80665 * math.tan(math.radians(35.0)))
    assert altitude_command(sticks_of(0, 0, 500, 0), 0.0, UNIT).horizontal_ne == (0.0, 0.0)


# -- the carrot (pure) -----------------------------------------------------------------------


def _carrot_run(carrot, command, seconds, position=(0.0, 0.0, -10.0), velocity=(0.0, 0.0, 0.0)):
    """Steps of 4 ms on from the carrot's last time (0 for a new one)."""
    t0 = 0.0 if carrot.time_s is None else carrot.time_s
    wp = None
    for k in range(1, round(seconds / 0.004) + 1):
        wp = carrot.step(command, t0 + k * 0.004, position, velocity, 0.0)
    return wp


def test_posctl_carrot_moves_at_the_command_on_a_leash_and_holds_where_the_vehicle_stops():
    carrot = ManualCarrot()
    still = ManualCommand((0.0, 0.0), 0.0, 0.0, False)
    assert _carrot_run(carrot, still, 0.1).position_ned_m == (0.0, 0.0, -10.0)
    north = ManualCommand((2.0, 0.0), 0.0, 0.0, False)
    wp = _carrot_run(carrot, north, 0.5)  # the vehicle stays put: the leash
    assert wp.position_ned_m[0] == pytest.approx(1.0, abs=0.01) and wp.speed_mps == 2.0
    wp = _carrot_run(carrot, north, 5.0)
    assert wp.position_ned_m[0] == pytest.approx(4.0 / (2 * BRAKE_MPS2) + LEASH_M)
    # Centred with the vehicle moving north at 2 m/s at 5 m: held where it can stop, with
    # room for the reference's ramp and lead.
    stop = 5.0 + 2.0 * (2.0 / (2 * BRAKE_MPS2) + STOP_RAMP_S) + STOP_LEAD_M
    wp = _carrot_run(carrot, still, 1.0, position=(5.0, 0.0, -10.0), velocity=(2.0, 0.0, 0.0))
    assert wp.position_ned_m == pytest.approx((stop, 0.0, -10.0))
    assert wp.speed_mps is None
    # And it stays there whatever pushes the vehicle (a hold).
    wp = _carrot_run(carrot, still, 1.0, position=(9.0, 3.0, -10.0))
    assert wp.position_ned_m == pytest.approx((stop, 0.0, -10.0))


def test_the_omni_hexs_hold_point_is_its_loops_lag_of_the_speed_ahead():
    carrot = ManualCarrot(OMNI_LAG_S)
    _carrot_run(carrot, ManualCommand((3.0, 0.0), 0.0, 0.0, False), 0.5)
    wp = _carrot_run(carrot, ManualCommand((0.0, 0.0), 0.0, 0.0, False), 0.1, velocity=(3.0, 0.0, 0.0))
    assert wp.position_ned_m == pytest.approx((3.0 * OMNI_LAG_S, 0.0, -10.0))


def test_altctl_carrot_follows_the_vehicle_so_nothing_holds_the_position():
    carrot = ManualCarrot()
    still = ManualCommand((0.0, 0.0), 0.0, 0.0, True)
    assert _carrot_run(carrot, still, 0.1).position_ned_m == (0.0, 0.0, -10.0)
    wp = _carrot_run(carrot, still, 0.1, position=(3.0, -2.0, -10.0))  # blown 3.6 m
    assert wp.position_ned_m == (3.0, -2.0, -10.0)
    pushed = _carrot_run(carrot, ManualCommand((2.0, 0.0), 0.0, 0.0, True), 0.1, position=(3.0, -2.0, -10.0))
    assert pushed.position_ned_m == pytest.approx((4.0, -2.0, -10.0))  # a T^2 / 2, T = 1 s
    coasting = _carrot_run(carrot, still, 0.1, position=(5.0, -2.0, -10.0), velocity=(1.5, 0.0, 0.0))
    assert coasting.position_ned_m == pytest.approx((5.0 + 1.5 * ALTITUDE_COAST, -2.0, -10.0))


def test_vertical_hold_never_below_the_ground_and_heading_leads_by_at_most_half_a_radian():
    carrot = ManualCarrot()
    down = ManualCommand((0.0, 0.0), 1.5, 0.0, False)
    wp = _carrot_run(carrot, down, 3.0, position=(0.0, 0.0, -0.3))
    assert wp.position_ned_m[2] == 0.0
    turn = ManualCommand((0.0, 0.0), 0.0, math.radians(150.0), False)
    wp = _carrot_run(carrot, turn, 2.0)
    assert wp.yaw_rad == pytest.approx(0.5)


# -- the vehicle: switch rule, flight, loss ----------------------------------------------------


def test_switch_is_denied_without_recent_manual_control_saying_why():
    rig = Rig()
    rig.observe(AIR)
    assert rig.result(cmd(ARM, 1)) == ACCEPTED
    for mode, name in ((POSCTL, "POSCTL"), (ALTCTL, "ALTCTL")):
        replies = rig.send(cmd(SET_MODE, *mode))
        assert of_type(replies, "COMMAND_ACK")[0].result == DENIED
        assert any(f"{name} refused: no manual control input" in t for t in texts(replies))
    rig.send(stick())
    rig.run(0.6, AIR)  # older than COM_RC_LOSS_T (0.5 s)
    replies = rig.send(cmd(SET_MODE, *POSCTL))
    assert any("no manual control input for 0.6 s" in t for t in texts(replies))
    rig.send(stick())
    assert rig.result(cmd(SET_MODE, *POSCTL)) == ACCEPTED and rig.v.mode == Mode.POSCTL
    assert rig.result(cmd(mavlink2.MAV_CMD_DO_SET_STANDARD_MODE,
                          mavlink2.MAV_STANDARD_MODE_ALTITUDE_HOLD)) == ACCEPTED
    assert rig.v.mode == Mode.ALTCTL


def test_manual_control_for_another_vehicle_is_not_the_stream():
    rig = Rig()
    rig.observe(AIR)
    rig.send(stick(target=2))
    assert rig.result(cmd(SET_MODE, *POSCTL)) == DENIED
    rig.send(stick(target=0))
    assert rig.result(cmd(SET_MODE, *POSCTL)) == ACCEPTED


def test_heartbeat_and_set_mode_carry_px4s_custom_modes():
    assert custom_mode_of(Mode.POSCTL) == 0x00030000 and custom_mode_of(Mode.ALTCTL) == 0x00020000
    assert custom_mode_of(Mode.FOLLOW_TARGET) == 0x08040000
    for mode in (Mode.POSCTL, Mode.ALTCTL, Mode.FOLLOW_TARGET):
        assert mode_of_custom(custom_mode_of(mode)) == mode
    rig = flying()
    beat = of_type(rig.tick(), "HEARTBEAT")[-1]
    assert beat.custom_mode == 0x00030000
    rig.send(stick())
    rig.send(mavlink2.MAVLink_set_mode_message(1, 1, 0x00020000))  # the old SET_MODE: ALTCTL
    assert rig.v.mode == Mode.ALTCTL


def test_posctl_holds_then_a_stick_moves_the_target_forward_in_the_heading_frame():
    rig = flying(state=state_at((0.0, 0.0, -10.0), yaw=math.pi / 2))  # heading east
    here = state_at((0.0, 0.0, -10.0), yaw=math.pi / 2)
    fly(rig, 1.0, (0, 0, 500, 0), here)
    assert target(rig).position_ned_m == pytest.approx((0.0, 0.0, -10.0))
    epoch = rig.v.plan.epoch
    fly(rig, 1.0, (1000, 0, 500, 0), here)  # full forward: east
    wp = target(rig)
    assert wp.position_ned_m[1] > 5.0 and abs(wp.position_ned_m[0]) < 1e-6
    assert wp.speed_mps == pytest.approx(10.0) and rig.v.plan.epoch > epoch + 10  # retargets
    fly(rig, 0.5, (0, 0, 500, 0), here)
    assert target(rig).position_ned_m == pytest.approx((0.0, 0.0, -10.0))  # centred: stops


def test_the_throttle_climbs_and_descends_within_px4s_vertical_limits():
    rig = flying()
    fly(rig, 0.5, (0, 0, 1000, 0))
    assert target(rig).speed_mps == pytest.approx(3.0)
    fly(rig, 0.5, (0, 0, 0, 0))
    assert target(rig).speed_mps == pytest.approx(1.5)


def test_on_the_ground_idle_until_the_throttle_climbs_then_idle_again_after_touchdown():
    rig = Rig()
    rig.observe(LANDED)
    rig.send(stick())
    assert rig.result(cmd(SET_MODE, *POSCTL)) == ACCEPTED  # disarmed, on the ground: allowed
    assert rig.result(cmd(ARM, 1)) == ACCEPTED
    fly(rig, 0.5, (0, 0, 500, 0), LANDED)
    assert rig.v.plan.kind == PlanKind.IDLE and rig.v.armed
    fly(rig, 0.2, (0, 0, 900, 0), LANDED)
    assert target(rig).position_ned_m[2] < -0.1  # climbing from the ground
    fly(rig, 0.5, (0, 0, 0, 0), LANDED)  # down again, on the ground
    assert rig.v.plan.kind == PlanKind.IDLE


@pytest.mark.parametrize(("code", "mode"), [(1, Mode.LOITER), (2, Mode.RTL), (3, Mode.LAND)])
def test_loss_after_com_rc_loss_t_takes_nav_rcl_act(code, mode):
    rig = flying()
    rig.v.params.set("NAV_RCL_ACT", float(code))
    out = rig.run(0.4, AIR)
    assert rig.v.mode == Mode.POSCTL and not any("lost" in t for t in texts(out))
    out = rig.run(0.3, AIR)
    assert rig.v.mode == mode
    assert sum("Manual control lost for 0.5 s" in t for t in texts(out)) == 1


def test_loss_actions_follow_px4s_numbering_and_disarm_cuts_the_motors():
    assert [rc_loss_action(c) for c in range(1, 7)] == ["hold", "return", "land", "return", "disarm", "disarm"]
    assert rc_loss_action(math.nan) == "return"
    rig = flying(mode=ALTCTL)
    rig.v.params.set("NAV_RCL_ACT", 6.0)
    rig.run(0.7, AIR)
    assert not rig.v.armed and rig.v.mode == Mode.LOITER


def test_a_stale_stream_flies_centred_sticks_until_the_failsafe():
    rig = flying()
    fly(rig, 0.2, (1000, 0, 500, 0))
    assert target(rig).speed_mps == pytest.approx(10.0)
    rig.run(0.3, AIR)  # no sticks for 0.3 s, within COM_RC_LOSS_T: still POSCTL
    assert rig.v.mode == Mode.POSCTL
    rig.v.params.set("COM_RC_LOSS_T", 0.2)
    rig.run(0.1, AIR)
    assert rig.v.mode == Mode.RTL


def test_new_parameters_have_px4s_names_defaults_and_ranges():
    params = Rig().v.params
    expected = {"COM_RC_LOSS_T": 0.5, "NAV_RCL_ACT": 2.0, "MPC_VEL_MANUAL": 10.0, "MPC_MAN_Y_MAX": 150.0,
                "MPC_MAN_TILT_MAX": 35.0, "MPC_HOLD_DZ": 0.1, "MPC_XY_MAN_EXPO": 0.6, "MPC_Z_MAN_EXPO": 0.6,
                "MPC_YAW_EXPO": 0.6}
    assert {name: params.get(name) for name in expected} == expected
    assert params.set("NAV_RCL_ACT", 0.0) is not None  # PX4's range is 1..6
    assert params.set("MPC_VEL_MANUAL", 2.0) is not None


# -- properties ----------------------------------------------------------------------------

_int16 = st.one_of(st.integers(-(2**15), 2**15 - 1), st.sampled_from([0, 500, 1000, -1000, 32767, -32768]))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["planar-hex", "omni-hex"]), st.sampled_from([POSCTL, ALTCTL]),
       st.lists(st.tuples(st.integers(0, 255), _int16, _int16, _int16, _int16), min_size=1, max_size=6),
       st.sampled_from([AIR, LANDED]))
def test_manual_control_never_raises_wedges_or_flies_nan(kind, mode, messages, state):
    rig = flying(kind, mode, state)
    for target_system, x, y, z, r in messages:
        rig.send(mavlink2.MAVLink_manual_control_message(target_system, x, y, z, r, 0xFFFF))
        rig.run(0.05, state)
        for w in rig.v.plan.waypoints:
            assert all(math.isfinite(c) for c in w.position_ned_m) and w.position_ned_m[2] <= 0.0
            assert w.yaw_rad is None or math.isfinite(w.yaw_rad)
            assert w.speed_mps is None or (math.isfinite(w.speed_mps) and w.speed_mps > 0.0)
    # Not wedged: the mode can be left and entered again, and centred sticks hold.
    assert rig.result(cmd(SET_MODE, 1, 4, 3)) == ACCEPTED  # AUTO.LOITER
    rig.send(stick())
    assert rig.result(cmd(SET_MODE, *POSCTL)) == ACCEPTED


# -- the two clocks (README, "Time") ---------------------------------------------------------


class _TwoClocks:
    """A vehicle driven with sim time and the ground-station clock apart, as in the pair."""

    def __init__(self) -> None:
        from hexlink.vehicle import Vehicle

        self.v = Vehicle("planar-hex")
        self.sim = self.wall = 0.0

    def step(self, dt_sim, dt_wall, msg=None):
        self.sim, self.wall = self.sim + dt_sim, self.wall + dt_wall
        out = [] if msg is None else self.v.handle(msg, self.sim, gcs_s=self.wall)
        out += self.v.observe(AIR, [9.8] * 6, None, self.sim, gcs_s=self.wall)
        return out + self.v.tick(self.sim, gcs_s=self.wall)


@pytest.mark.parametrize("stream", ["sticks", "setpoints"])
def test_the_sticks_age_and_the_offboard_streams_age_are_on_the_ground_station_clock(stream):
    """In the pair sim time runs at any pace against the wall: at 10x, 0.3 of a timeout of
    a station's silence is 3 s of sim time and no loss; 1.1 of it is, whatever sim time says."""
    from offboard_rig import local_ned

    rig = _TwoClocks()
    rig.step(100.0, 25.0)  # a pair at 4x, 100 s into its run
    rig.step(0.01, 0.01, cmd(ARM, 1))
    rig.step(0.01, 0.01, stick() if stream == "sticks" else local_ned(0.0, 0.0, -10.0))
    entry = cmd(SET_MODE, *POSCTL) if stream == "sticks" else cmd(SET_MODE, 1, 6, 0)
    assert of_type(rig.step(0.01, 0.01, entry), "COMMAND_ACK")[0].result == ACCEPTED
    timeout = {"sticks": 0.5, "setpoints": 1.0}[stream]  # COM_RC_LOSS_T, COM_OF_LOSS_T
    for _ in range(3):
        rig.step(1.0, 0.1 * timeout)  # 3 s of sim time, 0.3 of the timeout on the wall
    assert rig.v.mode in (Mode.POSCTL, Mode.OFFBOARD)
    for _ in range(8):
        rig.step(0.01, 0.1 * timeout)  # 1.1 of the timeout on the wall
    assert rig.v.mode == Mode.RTL
