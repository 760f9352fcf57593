"""The controllers' gains as parameters: hexlink names by loop (``LOC_``, ``LEL_``, ``PATH_``,
``LYA_``, ``GEO_``), PX4's own names for the ``px4`` baseline.

Defaults are read from the gains dataclasses, so the table cannot drift from the laws
(tests/test_params.py checks both ways).
"""

from __future__ import annotations

from hexlink.control.backstepping import LocomotionGains
from hexlink.control.geometric import GeometricGains
from hexlink.control.lyapunov import LyapunovGains
from hexlink.control.path import PathGains
from hexlink.control.px4_gains import Px4Gains
from hexlink.control.trajectory import LelkovGains
from hexlink.param_tables.spec import ParamSpec, gain_default

__all__ = ["BASELINE_GAIN_SPECS", "GAIN_CLASSES", "PAPER_GAIN_SPECS"]

_LOCO = LocomotionGains()
_LEL = LelkovGains()
_PATH = PathGains()
_LYA = LyapunovGains()
_PX4 = Px4Gains()
_GEO = GeometricGains()


def _loco(name, field, lo, hi, unit, text, **kw) -> ParamSpec:
    return ParamSpec(name, "locomotion", field, gain_default(_LOCO, field, kw.get("degrees", False)),
                     lo, hi, unit, text, **kw)


def _lel(name, field, lo, hi, unit, text, **kw) -> ParamSpec:
    return ParamSpec(name, "lelkov", field, gain_default(_LEL, field), lo, hi, unit, text, **kw)


def _path(name, field, lo, hi, unit, text, **kw) -> ParamSpec:
    return ParamSpec(name, "path", field, gain_default(_PATH, field, kw.get("degrees", False)),
                     lo, hi, unit, text, **kw)


def _lya(name, field, lo, hi, unit, text, index=None) -> ParamSpec:
    return ParamSpec(name, "lyapunov", field, gain_default(_LYA, field, index=index), lo, hi, unit, text,
                     index=index)


def _px4(name, field, lo, hi, unit, text, **kw) -> ParamSpec:
    return ParamSpec(name, "px4", field, gain_default(_PX4, field, kw.get("degrees", False)),
                     lo, hi, unit, text, **kw)


def _geo(name, field, lo, hi, unit, text) -> ParamSpec:
    return ParamSpec(name, "geometric", field, gain_default(_GEO, field), lo, hi, unit, text)


def _lya_axes(prefix, field, lo, hi, unit, text, axes) -> tuple[ParamSpec, ...]:
    return tuple(_lya(f"{prefix}_{axis}", field, lo, hi, unit, f"{text}, {axis} axis", index=i)
                 for i, axis in enumerate(axes))


# Ranges keep each loop well posed (no division by zero, no sign that the derivations of
# seed 000's errata exclude) and leave a wide margin around the published values; they
# are not a stability proof.
PAPER_GAIN_SPECS: tuple[ParamSpec, ...] = (
    # Locomotion loop, seed 000 eqs. 8-33 (errata 1-5, 10 applied).
    _loco("LOC_K2", "k2", 0.01, 50.0, "1/s", "north velocity gain k2 (eq. 16)"),
    _loco("LOC_N2", "n2", 0.0, 10.0, "", "north acceleration damping n2 (eq. 16, erratum 1)"),
    _loco("LOC_K4", "k4", 0.01, 50.0, "1/s", "east velocity gain k4"),
    _loco("LOC_N4", "n4", 0.0, 10.0, "", "east acceleration damping n4 (erratum 1)"),
    _loco("LOC_K6", "k6", 0.01, 50.0, "1/s", "vertical velocity gain k6 (eq. 33)"),
    _loco("LOC_K7", "k7", 0.01, 50.0, "1/s", "heading gain k7"),
    _loco("LOC_K8", "k8", 0.01, 50.0, "1/s", "heading rate gain k8 (erratum 3: positive)"),
    _loco("LOC_K9", "k9", 0.01, 50.0, "1/s", "pitch gain k9 (eq. 32)"),
    _loco("LOC_K10", "k10", 0.01, 50.0, "1/s", "pitch rate gain k10 (eq. 32, erratum 3)"),
    _loco("LOC_K11", "k11", 0.01, 50.0, "1/s", "roll gain k11"),
    _loco("LOC_K12", "k12", 0.01, 50.0, "1/s", "roll rate gain k12 (erratum 3)"),
    _loco("LOC_TILT_MAX", "max_tilt_rad", 5.0, 80.0, "deg", "tilt limit (erratum 10)",
          degrees=True),
    _loco("LOC_RATE_TAU", "desired_rate_tau_s", 0.0, 10.0, "s",
          "filter of eq. 21's desired-angle rate; 0 drops the term", zero_is_none=True),
    # Seed 000 trajectory loop (lelkov), eqs. 6-7 (errata 11-14 applied).
    _lel("LEL_KPX", "kpx", 0.0, 20.0, "1/s", "north position gain (eq. 6)"),
    _lel("LEL_KPY", "kpy", 0.0, 20.0, "1/s", "east position gain (eq. 6)"),
    _lel("LEL_KPZ", "kpz", 0.0, 20.0, "1/s", "down position gain (eq. 6)"),
    _lel("LEL_KPH", "kph", 0.0, 20.0, "1/s", "heading gain (eq. 6)"),
    _lel("LEL_KDX", "kdx", 0.0, 10.0, "", "north velocity damping (eq. 6, erratum 12)"),
    _lel("LEL_KDY", "kdy", 0.0, 10.0, "", "east velocity damping (eq. 6, erratum 12)"),
    _lel("LEL_KDZ", "kdz", 0.0, 10.0, "", "down velocity damping (eq. 6, erratum 12)"),
    _lel("LEL_KDH", "kdh", 0.0, 10.0, "", "heading rate damping (eq. 6, erratum 12)"),
    _lel("LEL_VMAX", "max_speed_mps", 0.1, 15.0, "m/s", "speed limit v_max (eq. 7, erratum 13)"),
    _lel("LEL_FLOOR", "limit_floor_fraction", 0.0, 1.0, "",
         "floor of each eq. 7 limit as a fraction of v_max (erratum 14)"),
    # Path-following loop (hexlink.control.path).
    _path("PATH_CRUISE", "cruise_speed_mps", 0.1, 15.0, "m/s",
          "mission cruise speed where no DO_CHANGE_SPEED says otherwise"),
    _path("PATH_ACC", "max_accel_mps2", 0.1, 10.0, "m/s^2", "horizontal acceleration limit"),
    _path("PATH_JERK", "max_jerk_mps3", 0.1, 50.0, "m/s^3", "horizontal jerk limit"),
    _path("PATH_ACC_Z", "max_vertical_accel_mps2", 0.1, 10.0, "m/s^2",
          "vertical acceleration limit"),
    _path("PATH_JERK_Z", "max_vertical_jerk_mps3", 0.1, 50.0, "m/s^3", "vertical jerk limit"),
    _path("PATH_BRAKE", "brake_accel_fraction", 0.05, 1.0, "",
          "share of the acceleration limit used for braking"),
    _path("PATH_CORNER_DV", "corner_velocity_jump_mps", 0.0, 5.0, "m/s",
          "largest velocity change allowed at a corner"),
    _path("PATH_PULL", "reference_pull_per_s", 0.0, 20.0, "1/s",
          "pull of the reference back onto the leg"),
    _path("PATH_KP", "position_kp", 0.0, 20.0, "1/s", "horizontal position gain"),
    _path("PATH_KD", "velocity_kd", 0.0, 20.0, "", "velocity error gain"),
    _path("PATH_KI", "position_ki", 0.0, 20.0, "1/s^2", "horizontal integral gain"),
    _path("PATH_KP_Z", "vertical_kp", 0.0, 20.0, "1/s", "vertical position gain"),
    _path("PATH_KI_Z", "vertical_ki", 0.0, 50.0, "1/s^2", "vertical integral gain"),
    _path("PATH_I_MAX", "max_integral_mps", 0.0, 5.0, "m/s", "integral term bound"),
    _path("PATH_CORR_MAX", "max_correction_mps", 0.0, 10.0, "m/s", "correction bound"),
    _path("PATH_LAG_MAX", "max_lag_m", 0.05, 20.0, "m",
          "lag after which the reference waits for the vehicle"),
    _path("PATH_YAWR_MAX", "max_yaw_rate_radps", 1.0, 360.0, "deg/s", "heading rate limit",
          degrees=True),
    _path("PATH_FF", "feedforward", 0.0, 2.0, "",
          "scale of the velocity-response feed-forward; 0 disables it"),
    _path("PATH_APPR_TAU", "approach_tau_s", 0.01, 5.0, "s",
          "time constant of the last approach to a target speed"),
    _path("PATH_SMOOTH_TAU", "smoothing_tau_s", 0.01, 2.0, "s", "reference smoothing filter"),
    # Seed 001's eq. 29 (omni-hex): K1, K2 diagonal, the attitude potential's bound.
    *_lya_axes("LYA_K1_POS", "position_stiffness", 0.01, 100.0, "1/s^2",
               "position stiffness K1 (eq. 29)", "NED"),
    _lya("LYA_K1_ATT", "attitude_stiffness", 0.01, 100.0, "1/s^2",
         "attitude stiffness K1 (eq. 29; one value: the bounded potential needs it isotropic)"),
    *_lya_axes("LYA_K2_VEL", "velocity_damping", 0.01, 100.0, "1/s", "velocity damping K2 (eq. 29)", "NED"),
    *_lya_axes("LYA_K2_RATE", "rate_damping", 0.01, 100.0, "1/s", "body-rate damping K2 (eq. 29)", "XYZ"),
    _lya("LYA_GIBBS_MAX", "gibbs_limit", 0.1, 100.0, "",
         "bound on the Gibbs attitude error |sigma| (tan of half the largest full-stiffness error)"),
    _lya("LYA_DI_BW", "observer_bandwidth_per_s", 0.1, 100.0, "rad/s",
         "lyapunov-di: bandwidth of the disturbance estimate"),
)

BASELINE_GAIN_SPECS: tuple[ParamSpec, ...] = (
    # The px4 baseline (hexlink.control.px4_gains): PX4's names, defaults and, mostly, ranges
    # (widened where PX4's floor is a tuning habit, not a need: D and I gains may be 0, the
    # cruise and acceleration may be as slow as seed 000's missions). Served only while the
    # px4 controller flies (CONTROLLER_GAIN_GROUPS), after everything else, so that every
    # other parameter keeps its index.
    _px4("MPC_XY_P", "xy_p", 0.0, 2.0, "1/s", "horizontal position gain"),
    _px4("MPC_Z_P", "z_p", 0.1, 1.5, "1/s", "vertical position gain"),
    _px4("MPC_XY_VEL_P_ACC", "xy_vel_p_acc", 1.2, 5.0, "1/s", "horizontal velocity P gain, m/s^2 per m/s"),
    _px4("MPC_XY_VEL_I_ACC", "xy_vel_i_acc", 0.0, 60.0, "1/s^2", "horizontal velocity I gain, m/s^2 per m"),
    _px4("MPC_XY_VEL_D_ACC", "xy_vel_d_acc", 0.0, 2.0, "", "horizontal velocity D gain, m/s^2 per m/s^2"),
    _px4("MPC_Z_VEL_P_ACC", "z_vel_p_acc", 2.0, 15.0, "1/s", "vertical velocity P gain, m/s^2 per m/s"),
    _px4("MPC_Z_VEL_I_ACC", "z_vel_i_acc", 0.0, 3.0, "1/s^2", "vertical velocity I gain, m/s^2 per m"),
    _px4("MPC_Z_VEL_D_ACC", "z_vel_d_acc", 0.0, 2.0, "", "vertical velocity D gain, m/s^2 per m/s^2"),
    _px4("MPC_VELD_LP", "veld_lp_hz", 0.0, 50.0, "Hz", "low-pass of the acceleration the D terms use; 0: none"),
    _px4("MPC_XY_VEL_MAX", "xy_vel_max", 0.5, 20.0, "m/s", "largest horizontal velocity setpoint"),
    _px4("MPC_TILTMAX_AIR", "tiltmax_air_rad", 20.0, 89.0, "deg", "tilt limit", degrees=True),
    _px4("MPC_THR_HOVER", "thr_hover", 0.1, 0.8, "norm", "collective thrust that hovers (m g / 6 T_max)"),
    _px4("MPC_THR_MIN", "thr_min", 0.05, 0.5, "norm", "least collective thrust"),
    _px4("MPC_THR_MAX", "thr_max", 0.5, 1.0, "norm", "largest collective thrust"),
    _px4("MPC_XY_CRUISE", "xy_cruise", 0.5, 20.0, "m/s", "mission speed where no DO_CHANGE_SPEED says otherwise"),
    _px4("MPC_Z_V_AUTO_UP", "z_v_auto_up", 0.5, 8.0, "m/s", "mission climb rate"),
    _px4("MPC_Z_V_AUTO_DN", "z_v_auto_dn", 0.5, 4.0, "m/s", "mission descent rate"),
    _px4("MPC_ACC_HOR", "acc_hor", 0.5, 15.0, "m/s^2", "mission horizontal acceleration"),
    _px4("MPC_ACC_UP_MAX", "acc_up_max", 1.0, 8.0, "m/s^2", "mission upward acceleration"),
    _px4("MPC_ACC_DOWN_MAX", "acc_down_max", 1.0, 4.0, "m/s^2", "mission downward acceleration"),
    _px4("MPC_JERK_AUTO", "jerk_auto", 1.0, 80.0, "m/s^3", "mission jerk limit"),
    _px4("MPC_XY_TRAJ_P", "xy_traj_p", 0.1, 1.0, "", "share of MPC_ACC_HOR used in a corner"),
    _px4("MPC_XY_ERR_MAX", "xy_err_max", 0.0, 10.0, "m",
         "lag of the vehicle at which the trajectory waits for it; 0 disables"),
    _px4("MPC_YAWRAUTO_MAX", "yawrauto_max_radps", 5.0, 360.0, "deg/s", "mission heading rate",
         degrees=True),
    _px4("MC_ROLL_P", "roll_p", 0.0, 12.0, "1/s", "roll attitude gain"),
    _px4("MC_PITCH_P", "pitch_p", 0.0, 12.0, "1/s", "pitch attitude gain"),
    _px4("MC_YAW_P", "yaw_p", 0.0, 5.0, "1/s", "yaw attitude gain"),
    _px4("MC_YAW_WEIGHT", "yaw_weight", 0.0, 1.0, "", "share of the heading error corrected with the tilt"),
    _px4("MC_ROLLRATE_MAX", "rollrate_max_radps", 10.0, 1800.0, "deg/s", "roll rate limit", degrees=True),
    _px4("MC_PITCHRATE_MAX", "pitchrate_max_radps", 10.0, 1800.0, "deg/s", "pitch rate limit",
         degrees=True),
    _px4("MC_YAWRATE_MAX", "yawrate_max_radps", 10.0, 1800.0, "deg/s", "yaw rate limit", degrees=True),
    _px4("MC_ROLLRATE_P", "rollrate_p", 0.01, 0.5, "s", "roll rate P gain, normalised torque per rad/s"),
    _px4("MC_ROLLRATE_I", "rollrate_i", 0.0, 5.0, "", "roll rate I gain"),
    _px4("MC_ROLLRATE_D", "rollrate_d", 0.0, 0.05, "s^2", "roll rate D gain"),
    _px4("MC_ROLLRATE_FF", "rollrate_ff", 0.0, 1.0, "s", "roll rate feed-forward"),
    _px4("MC_PITCHRATE_P", "pitchrate_p", 0.01, 0.6, "s", "pitch rate P gain, normalised torque per rad/s"),
    _px4("MC_PITCHRATE_I", "pitchrate_i", 0.0, 5.0, "", "pitch rate I gain"),
    _px4("MC_PITCHRATE_D", "pitchrate_d", 0.0, 0.05, "s^2", "pitch rate D gain"),
    _px4("MC_PITCHRATE_FF", "pitchrate_ff", 0.0, 1.0, "s", "pitch rate feed-forward"),
    _px4("MC_YAWRATE_P", "yawrate_p", 0.0, 1.0, "s", "yaw rate P gain, normalised torque per rad/s"),
    _px4("MC_YAWRATE_I", "yawrate_i", 0.0, 5.0, "", "yaw rate I gain"),
    _px4("MC_YAWRATE_D", "yawrate_d", 0.0, 0.05, "s^2", "yaw rate D gain"),
    _px4("MC_YAWRATE_FF", "yawrate_ff", 0.0, 1.0, "s", "yaw rate feed-forward"),
    _px4("MC_RR_INT_LIM", "rr_int_lim", 0.0, 1.0, "norm", "roll rate integral bound"),
    _px4("MC_PR_INT_LIM", "pr_int_lim", 0.0, 1.0, "norm", "pitch rate integral bound"),
    _px4("MC_YR_INT_LIM", "yr_int_lim", 0.0, 1.0, "norm", "yaw rate integral bound"),
    _px4("IMU_DGYRO_CUTOFF", "dgyro_cutoff_hz", 0.0, 1000.0, "Hz",
         "low-pass of the angular acceleration the rate D terms use; 0: none"),
    # hexlink's, in PX4's group: what a unit of normalised torque is on this airframe.
    _px4("MC_ROLL_TQ_ACC", "roll_tq_acc_radps2", 1.0, 5000.0, "rad/s^2",
         "roll acceleration of a unit of normalised torque (hexlink's; x500's 252)"),
    _px4("MC_PITCH_TQ_ACC", "pitch_tq_acc_radps2", 1.0, 5000.0, "rad/s^2",
         "pitch acceleration of a unit of normalised torque (hexlink's; x500's 156)"),
    _px4("MC_YAW_TQ_ACC", "yaw_tq_acc_radps2", 1.0, 5000.0, "rad/s^2",
         "yaw acceleration of a unit of normalised torque (hexlink's; x500's 32.5)"),
    # The omni-hex's geometric baseline (hexlink.control.geometric): served only while it flies
    # (CONTROLLER_GAIN_GROUPS), after everything else, so that every other parameter keeps its index.
    _geo("GEO_POS_WN", "position_natural_frequency_radps", 0.05, 20.0, "rad/s",
         "geometric: position loop natural frequency (k_x = m wn^2)"),
    _geo("GEO_POS_ZETA", "position_damping_ratio", 0.1, 5.0, "",
         "geometric: position loop damping ratio (k_v = 2 zeta wn m)"),
    _geo("GEO_POS_I", "position_integral_per_s", 0.0, 5.0, "1/s",
         "geometric: position integral rate a (k_i = m wn^2 a); 0 makes the loop a PD"),
    _geo("GEO_I_ERR_MAX", "integral_error_limit_m", 0.0, 10.0, "m",
         "geometric: each axis of the integrated position error is clipped to this"),
    _geo("GEO_I_MAX", "integral_limit_mps2", 0.0, 20.0, "m/s^2",
         "geometric: bound on each axis of the integral's acceleration"),
    _geo("GEO_ATT_WN", "attitude_natural_frequency_radps", 0.1, 50.0, "rad/s",
         "geometric: attitude loop natural frequency (k_R = J wn^2, Lee et al. eq. 16)"),
    _geo("GEO_ATT_ZETA", "attitude_damping_ratio", 0.1, 5.0, "",
         "geometric: attitude loop damping ratio (k_Omega = 2 zeta wn J)"),
)

GAIN_CLASSES = {"locomotion": LocomotionGains, "lelkov": LelkovGains, "path": PathGains,
                "lyapunov": LyapunovGains, "px4": Px4Gains, "geometric": GeometricGains}
"""The gains dataclass of each gain group."""
