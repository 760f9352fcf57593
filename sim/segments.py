"""Step-response figures of a pose-command mission, one set per command segment.

Seed 001 (Section 4) flies five position-attitude waypoints as steps and judges the result
from Figs. 2-3: each command is reached, and a pure translation leaves the attitude alone
(w4, w5) while a pure rotation leaves the position alone (w3). These functions turn a
recorded trace into those claims as numbers. They are pure (arrays in, numbers out), so a
synthetic step response with a known settling time and overshoot tests them.

A *segment* is a run of samples with one commanded item (constant target index). Its step
is the change of the commanded pose at its start; for the first segment, the change from
the pose the vehicle had at the first sample ("all the vehicle's states are null").

Definitions
-----------
settling time : from the segment start until the error to the new command enters the band
    of 2 % of the step size and stays in it to the end of the segment; 0 if it never
    leaves, None if it is still outside at the segment's last sample
overshoot : how far the response goes past the command along the step direction, in % of
    the step (for the attitude: along the axis of the commanded rotation)
deviation : in a segment where one quantity's command did not change, the largest move of
    that quantity away from where it was at the segment start (the cross-coupling the paper
    says is absent)

Errors are the Euclidean distance (m) for position and the rotation angle (deg) between
the attitude and its command for attitude.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

__all__ = [
    "ATTITUDE_STEP_MIN_RAD",
    "POSITION_STEP_MIN_M",
    "SETTLING_BAND",
    "SegmentMetrics",
    "attitude_along_axis_rad",
    "attitude_angles_rad",
    "overshoot_pct",
    "segment_bounds",
    "segment_metrics",
    "settling_time_s",
]

SETTLING_BAND = 0.02  # 2 % of the step
# Below these a command is "not stepped": the mission file's geodetic round trip leaves
# micrometre and micro-degree differences between items that mean the same pose.
POSITION_STEP_MIN_M = 1e-3
ATTITUDE_STEP_MIN_RAD = math.radians(0.01)


class SegmentMetrics(NamedTuple):
    """Figures of one segment (the keys of ``hexsim run --json``'s ``segments``).

    ``*_settling_s`` and ``*_overshoot_pct`` are None where that quantity was not stepped
    (and settling also where it did not settle within the segment); the deviations are None
    where that quantity WAS stepped.
    """

    start_s: float
    end_s: float
    position_step_m: float
    attitude_step_deg: float
    position_settling_s: float | None
    attitude_settling_s: float | None
    position_overshoot_pct: float | None
    attitude_overshoot_pct: float | None
    final_position_error_m: float
    final_attitude_error_deg: float
    max_position_deviation_m: float | None
    max_attitude_deviation_deg: float | None

    def as_dict(self, digits: int = 4) -> dict:
        """The JSON object of this segment (rounded; no start/end times)."""
        out = {}
        for key, value in self._asdict().items():
            if key in ("start_s", "end_s"):
                continue
            out[key] = None if value is None else round(float(value), digits)
        return out


def segment_bounds(target_index: Sequence[int]) -> list[tuple[int, int]]:
    """Half-open sample ranges ``[start, end)`` over which the target index is constant."""
    index = np.asarray(target_index)
    if index.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(index)) + 1
    edges = [0, *cuts.tolist(), int(index.size)]
    return list(itertools.pairwise(edges))


def settling_time_s(time_s: np.ndarray, error: np.ndarray, band: float) -> float | None:
    """Time from ``time_s[0]`` after which ``error <= band`` holds to the last sample.

    0.0 if the error is never outside the band, None if it is outside at the last sample.
    """
    outside = np.flatnonzero(np.asarray(error) > band)
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    if last + 1 >= len(time_s):
        return None
    return float(time_s[last + 1] - time_s[0])


def overshoot_pct(along_step: np.ndarray, step: float) -> float:
    """Overshoot in % of ``step`` from the signed error along the step direction.

    ``along_step`` is (response - command) projected on the step direction: it starts near
    ``-step`` and is positive once the response has gone past the command.
    """
    return max(0.0, float(np.max(along_step))) / step * 100.0


def _quats(q) -> np.ndarray:
    return np.asarray(q, dtype=float).reshape(-1, 4)


def attitude_angles_rad(quaternions, reference) -> np.ndarray:
    """Rotation angle (rad, 0..pi) from ``reference`` (one quaternion, or one per sample) to
    each of ``quaternions`` (w, x, y, z)."""
    q, r = _quats(quaternions), _quats(reference)
    dot = np.abs(np.sum(q * r, axis=1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def _conj_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a^* b`` row by row (Hamilton, scalar first)."""
    aw, ax, ay, az = a[:, 0], -a[:, 1], -a[:, 2], -a[:, 3]
    bw, bx, by, bz = b[:, 0], b[:, 1], b[:, 2], b[:, 3]
    return np.column_stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def _rotation_vectors(q: np.ndarray) -> np.ndarray:
    """theta * n of each unit quaternion, short way."""
    q = np.where(q[:, :1] < 0.0, -q, q)
    s = np.linalg.norm(q[:, 1:], axis=1)
    angle = 2.0 * np.arctan2(s, q[:, 0])
    k = np.where(s > 1e-12, angle / np.maximum(s, 1e-300), 2.0)
    return q[:, 1:] * k[:, None]


def attitude_along_axis_rad(quaternions, command, axis) -> np.ndarray:
    """Signed attitude error along a unit rotation ``axis`` (command frame), rad.

    The error of each sample is the rotation vector of ``command^* q`` (the vehicle's body
    relative to the commanded one, as eq. 19's D~); its component on ``axis`` is what the
    overshoot of an attitude step is read from.
    """
    q = _quats(quaternions)
    c = np.broadcast_to(_quats(command), q.shape)
    return _rotation_vectors(_conj_mul(c, q)) @ np.asarray(axis, dtype=float)


def _segment(
    t: np.ndarray,
    p: np.ndarray,
    q: np.ndarray,
    goal_p: np.ndarray,
    goal_q: np.ndarray,
    previous_p: np.ndarray,
    previous_q: np.ndarray,
) -> SegmentMetrics:
    """Figures of one segment from its samples, its command and the previous command."""
    delta = goal_p - previous_p
    position_step = float(np.linalg.norm(delta))
    attitude_step = float(attitude_angles_rad(goal_q, previous_q)[0])
    position_error = np.linalg.norm(p - goal_p, axis=1)
    attitude_error = attitude_angles_rad(q, goal_q)
    pos_settle = pos_over = att_settle = att_over = pos_dev = att_dev = None
    if position_step > POSITION_STEP_MIN_M:
        pos_settle = settling_time_s(t, position_error, SETTLING_BAND * position_step)
        pos_over = overshoot_pct((p - goal_p) @ (delta / position_step), position_step)
    else:
        pos_dev = float(np.linalg.norm(p - p[0], axis=1).max())
    if attitude_step > ATTITUDE_STEP_MIN_RAD:
        att_settle = settling_time_s(t, attitude_error, SETTLING_BAND * attitude_step)
        # The commanded rotation's axis, seen from the new command: command^* previous.
        axis = _rotation_vectors(_conj_mul(goal_q[None, :], previous_q[None, :]))[0]
        axis = -axis / np.linalg.norm(axis)  # from previous towards the command
        along = attitude_along_axis_rad(q, goal_q, axis)
        att_over = overshoot_pct(along, attitude_step)
    else:
        att_dev = math.degrees(float(attitude_angles_rad(q, q[0]).max()))
    return SegmentMetrics(
        float(t[0]), float(t[-1]), position_step, math.degrees(attitude_step),
        pos_settle, att_settle, pos_over, att_over,
        float(position_error[-1]), math.degrees(float(attitude_error[-1])), pos_dev, att_dev,
    )


def segment_metrics(
    time_s: Sequence[float],
    position_ned_m,
    quaternion,
    goal_position_ned_m,
    goal_quaternion,
    target_index: Sequence[int],
) -> list[SegmentMetrics]:
    """Figures of every segment of a trace (samples at the control rate).

    Parameters
    ----------
    time_s : (n,) sample times, s
    position_ned_m : (n, 3) vehicle positions, m
    quaternion : (n, 4) vehicle attitudes (w, x, y, z), body to NED
    goal_position_ned_m, goal_quaternion : (n, 3), (n, 4) the commanded item at each sample
        (the step target, not a smoothed reference)
    target_index : (n,) commanded item index; a change starts a new segment

    Returns
    -------
    One :class:`SegmentMetrics` per segment, in order.
    """
    t = np.asarray(time_s, dtype=float)
    p = np.asarray(position_ned_m, dtype=float).reshape(-1, 3)
    q = _quats(quaternion)
    gp = np.asarray(goal_position_ned_m, dtype=float).reshape(-1, 3)
    gq = _quats(goal_quaternion)
    out = []
    previous_p, previous_q = p[0], q[0]  # the pose before the first command
    for start, end in segment_bounds(target_index):
        out.append(_segment(t[start:end], p[start:end], q[start:end], gp[start], gq[start],
                            previous_p, previous_q))
        previous_p, previous_q = gp[start], gq[start]
    return out
