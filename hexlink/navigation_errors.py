"""How far an estimate of the vehicle's state is from the truth: the issue 13 accuracy figures.

One definition for the in-process runner (:class:`sim.onboard_navigation.EstimateErrors`,
one sample per control step) and for ``hexlink report`` on a log
(:mod:`hexlink.estimate_report`, one sample per estimate the vehicle sent):

* horizontal position error: sqrt(dn^2 + de^2), m; vertical: dd, m (estimate less truth);
* velocity error: the norm of the NED velocity difference, m/s;
* roll / pitch error: the roll and pitch of the error rotation ``q_truth^-1 q_estimate``, so
  that a heading error does not leak into them; its RMS is taken over both,
  sqrt(mean((roll^2 + pitch^2) / 2));
* yaw error: the estimate's heading less the true one, wrapped to [-pi, pi).

:func:`rms_figures` turns sums of squares into the figures both report (RMS in m, m/s and
deg, the largest horizontal error, the sample count), rounded to 0.1 mm / 0.1 mdeg.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from hexlink.geometry import quat_conjugate, quat_multiply, quat_to_euler, wrap_pi

__all__ = ["attitude_errors", "rms_figures"]


def attitude_errors(estimate_q: Sequence[float], truth_q: Sequence[float]) -> tuple[float, float, float]:
    """(roll, pitch, yaw) errors, rad, of the body-to-NED quaternion ``estimate_q`` (w, x, y,
    z) against ``truth_q``: roll and pitch of the error rotation, and the wrapped heading
    difference (module docstring)."""
    error = quat_multiply(quat_conjugate(truth_q), estimate_q)
    roll, pitch, _ = quat_to_euler(error)
    yaw = wrap_pi(quat_to_euler(estimate_q)[2] - quat_to_euler(truth_q)[2])
    return roll, pitch, yaw


def rms_figures(samples: int, horizontal_m2: float, vertical_m2: float, velocity_mps2: float,
                tilt_rad2: float, yaw_rad2: float, max_horizontal_m: float,
                attitude_samples: int | None = None) -> dict[str, float]:
    """The figures of ``samples`` errors from their sums of squares: horizontal (dn^2 + de^2),
    vertical, velocity (the squared norm), tilt ((roll^2 + pitch^2) / 2) and yaw (rad^2);
    the attitude sums are over ``attitude_samples`` when they were taken apart (a log sends
    position and attitude at different rates).

    Returns
    -------
    dict: ``samples``, ``horizontal_rms_m``, ``vertical_rms_m``, ``velocity_rms_mps``,
    ``roll_pitch_rms_deg``, ``yaw_rms_deg``, ``horizontal_max_m``.
    """
    n = max(samples, 1)
    k = n if attitude_samples is None else max(attitude_samples, 1)
    return {
        "samples": samples,
        "horizontal_rms_m": round(math.sqrt(horizontal_m2 / n), 4),
        "vertical_rms_m": round(math.sqrt(vertical_m2 / n), 4),
        "velocity_rms_mps": round(math.sqrt(velocity_mps2 / n), 4),
        "roll_pitch_rms_deg": round(math.degrees(math.sqrt(tilt_rad2 / k)), 4),
        "yaw_rms_deg": round(math.degrees(math.sqrt(yaw_rad2 / k)), 4),
        "horizontal_max_m": round(max_horizontal_m, 4),
    }
