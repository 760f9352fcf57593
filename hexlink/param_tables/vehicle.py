"""The vehicle's own settings as parameters: mission, failsafes, geofence, offboard, battery,
manual control and Follow Me.

PX4's names, meanings, ranges and (mostly) defaults wherever PX4 has the parameter; the
comments say where hexlink differs and why. New settings go at the end of the table, so
that every older parameter keeps its index.
"""

from __future__ import annotations

from hexlink.control.route import DEFAULT_ACCEPTANCE_RADIUS_M
from hexlink.param_tables.spec import ParamSpec

__all__ = ["VEHICLE_SPECS"]

VEHICLE_SPECS: tuple[ParamSpec, ...] = (
    # Mission settings (PX4's names).
    ParamSpec("NAV_ACC_RAD", "mission", None, DEFAULT_ACCEPTANCE_RADIUS_M, 0.05, 50.0, "m",
              "acceptance radius of waypoints that give none"),
    ParamSpec("MIS_TAKEOFF_ALT", "mission", None, 5.0, 0.5, 500.0, "m",
              "takeoff altitude above home when a takeoff gives none"),
    ParamSpec("RTL_RETURN_ALT", "mission", None, 5.0, 0.0, 500.0, "m",
              "lowest altitude above home for the flight home (return mode)"),
    ParamSpec("MPC_LAND_SPEED", "mission", None, 1.0, 0.1, 5.0, "m/s",
              "speed of the final descent when landing"),
    ParamSpec("NAV_DLL_ACT", "mission", None, 0.0, 0.0, 3.0, "",
              "GCS link loss action: 0 continue, 1 hold, 2 return, 3 land", integer=True),
    ParamSpec("COM_DL_LOSS_T", "mission", None, 10.0, 1.0, 300.0, "s",
              "GCS heartbeat silence that counts as link loss"),
    ParamSpec("COM_DISARM_LAND", "mission", None, 2.0, 0.0, 60.0, "s",
              "time on the ground after a landing before the motors are disarmed"),
    # Mission feasibility (hexlink.mission.feasibility), checked at every upload's final
    # ACK and every mission file loaded. The distances have PX4's names, ranges and the
    # default PX4 gave both while it refused missions by them (900 m); 0 disables either.
    ParamSpec("MIS_DIST_1WP", "mission", None, 900.0, 0.0, 10_000.0, "m",
              "largest horizontal distance from home to a mission's first waypoint; 0 disables"),
    ParamSpec("MIS_DIST_WPS", "mission", None, 900.0, 0.0, 10_000.0, "m",
              "largest horizontal distance between consecutive mission waypoints; 0 disables"),
    # hexlink's (PX4 has none; its geofence's GF_MAX_VER_DIST is another limit): the lowest
    # a waypoint or takeoff may be (the takeoff command's 0.5 m) and the highest any item
    # may be (120 m, the open-category ceiling; at most the takeoff command's 500 m).
    ParamSpec("MIS_MIN_ALT", "mission", None, 0.5, 0.0, 50.0, "m",
              "lowest altitude above home of a mission waypoint or takeoff (hexlink's)"),
    ParamSpec("MIS_MAX_ALT", "mission", None, 120.0, 1.0, 500.0, "m",
              "highest altitude above home of a mission item (hexlink's)"),
    # PX4's name and meaning; PX4's default is 0 (refuse), hexlink's 1: a simulator whose
    # purpose includes rotor-failure tests (hexlink.vehicle.failure_injection). Last in the
    # table of the first round's parameters; later ones go after it, so that every older
    # parameter keeps its index.
    ParamSpec("SYS_FAILURE_EN", "system", None, 1.0, 0.0, 1.0, "",
              "failure injection (MAV_CMD_INJECT_FAILURE): 1 accepted, 0 refused", integer=True),
    # Geofence (hexlink.vehicle.geofence), PX4's names, numbering and defaults; after
    # SYS_FAILURE_EN, so that every older parameter keeps its index.
    ParamSpec("GF_ACTION", "mission", None, 2.0, 0.0, 5.0, "",
              "geofence breach action: 0 none, 1 warn, 2 hold, 3 return, 4 (terminate) lands, 5 land",
              integer=True),
    ParamSpec("GF_MAX_HOR_DIST", "mission", None, 0.0, 0.0, 10_000.0, "m",
              "largest horizontal distance from home before a geofence breach; 0 disables"),
    ParamSpec("GF_MAX_VER_DIST", "mission", None, 0.0, 0.0, 10_000.0, "m",
              "highest altitude above home before a geofence breach; 0 disables"),
    # PX4's names, defaults and ranges (issue 15), after every older parameter so that those
    # keep their indices.
    ParamSpec("COM_DISARM_PRFLT", "mission", None, 10.0, -1.0, 60.0, "s",
              "time armed on the ground without a launch before the motors are disarmed; <= 0 never"),
    ParamSpec("MPC_Z_VEL_MAX_UP", "mission", None, 3.0, 0.5, 8.0, "m/s",
              "fastest climb of a leg the vehicle plans or a mission gives a speed"),
    ParamSpec("MPC_Z_VEL_MAX_DN", "mission", None, 1.5, 0.5, 4.0, "m/s",
              "fastest descent of a leg the vehicle plans or a mission gives a speed"),
    # OFFBOARD (hexlink.vehicle.offboard): PX4's names, numbering, defaults and ranges.
    ParamSpec("COM_OF_LOSS_T", "mission", None, 1.0, 0.0, 60.0, "s",
              "setpoint stream silence that counts as offboard loss"),
    ParamSpec("COM_OBL_RC_ACT", "mission", None, 0.0, 0.0, 7.0, "",
              "offboard loss action: 0-3 return (0-2 need RC, which hexlink has not), 4 land, "
              "5 hold, 6-7 disarm", integer=True),
    # The battery failsafe (hexlink.vehicle.battery_monitor): PX4's names, defaults and ranges,
    # except COM_LOW_BAT_ACT's default (PX4's 0, warn only; hexlink's 3, return at critical and
    # land at emergency). After every older always-served parameter, so that those keep their
    # indices, and before the controllers' gains, which are served only while theirs flies.
    ParamSpec("BAT_LOW_THR", "system", None, 0.15, 0.12, 0.5, "norm",
              "remaining charge below which the battery is low (warning)"),
    ParamSpec("BAT_CRIT_THR", "system", None, 0.07, 0.05, 0.25, "norm",
              "remaining charge below which the battery is critical (COM_LOW_BAT_ACT)"),
    ParamSpec("BAT_EMERGEN_THR", "system", None, 0.05, 0.03, 0.1, "norm",
              "remaining charge below which the battery is an emergency (COM_LOW_BAT_ACT)"),
    ParamSpec("COM_LOW_BAT_ACT", "system", None, 3.0, 0.0, 3.0, "",
              "battery failsafe: 0 warn, 1 return, 2 land, 3 return at critical then land at emergency",
              integer=True),
    # POSCTL and ALTCTL from MANUAL_CONTROL (hexlink.vehicle.manual, .sticks): PX4's names,
    # defaults and ranges, after every older parameter so that those keep their indices.
    # COM_RC_LOSS_T is timed on the ground-station clock (README, "Time"); NAV_RCL_ACT's 5
    # (terminate) disarms, as hexlink has no flight termination, and 4 (no PX4 meaning) returns.
    ParamSpec("COM_RC_LOSS_T", "mission", None, 0.5, 0.0, 35.0, "s",
              "manual control (MANUAL_CONTROL) silence that counts as its loss"),
    ParamSpec("NAV_RCL_ACT", "mission", None, 2.0, 1.0, 6.0, "",
              "manual control loss action in POSCTL/ALTCTL: 1 hold, 2 return, 3 land, 5-6 disarm",
              integer=True),
    ParamSpec("MPC_VEL_MANUAL", "mission", None, 10.0, 3.0, 20.0, "m/s",
              "horizontal speed of a full stick in POSCTL"),
    ParamSpec("MPC_MAN_Y_MAX", "mission", None, 150.0, 0.0, 400.0, "deg/s",
              "yaw rate of a full yaw stick in POSCTL and ALTCTL"),
    ParamSpec("MPC_MAN_TILT_MAX", "mission", None, 35.0, 1.0, 70.0, "deg",
              "tilt of a full stick in ALTCTL"),
    ParamSpec("MPC_HOLD_DZ", "mission", None, 0.1, 0.0, 1.0, "norm",
              "stick dead zone about the centre in POSCTL and ALTCTL"),
    ParamSpec("MPC_XY_MAN_EXPO", "mission", None, 0.6, 0.0, 1.0, "norm",
              "expo of the horizontal sticks (0 linear, 1 cubic)"),
    ParamSpec("MPC_Z_MAN_EXPO", "mission", None, 0.6, 0.0, 1.0, "norm",
              "expo of the throttle stick (0 linear, 1 cubic)"),
    ParamSpec("MPC_YAW_EXPO", "mission", None, 0.6, 0.0, 1.0, "norm",
              "expo of the yaw stick (0 linear, 1 cubic)"),
    # Follow Me (hexlink.vehicle.follow_me): the FLW_TGT_* parameters MAVSDK's FollowMe plugin
    # reads and writes, with PX4's defaults and ranges (PX4 gives FLW_TGT_HT and _DST no
    # maximum; 500 m here).
    ParamSpec("FLW_TGT_HT", "mission", None, 8.0, 8.0, 500.0, "m",
              "follow height above home (FLW_TGT_ALT_M 0, 1) or above the target (2)"),
    ParamSpec("FLW_TGT_DST", "mission", None, 8.0, 1.0, 500.0, "m",
              "horizontal distance from the target in AUTO.FOLLOW_TARGET"),
    ParamSpec("FLW_TGT_FA", "mission", None, 180.0, -180.0, 180.0, "deg",
              "follow angle from the target's course, clockwise: 0 in front, 180 behind"),
    ParamSpec("FLW_TGT_RS", "mission", None, 0.1, 0.0, 1.0, "norm",
              "smoothing of the target's position: 0 takes each report as it is, 1 smooths most"),
    ParamSpec("FLW_TGT_ALT_M", "mission", None, 0.0, 0.0, 2.0, "",
              "follow altitude: 0 above home, 1 above the terrain (flat: home), 2 above the target",
              integer=True),
    ParamSpec("FLW_TGT_MAX_VEL", "mission", None, 5.0, 0.0, 20.0, "m/s",
              "fastest the vehicle circles the target when the follow angle moves"),
)
