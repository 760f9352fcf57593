"""The papers' figure of merit, the trajectory offset, of a track against its mission.

The offset (docs/missions.md#offset) is the distance from the vehicle to the nearest point
of the polyline through the mission's waypoints, the start included, where the start is the
vehicle's position at first motion. The track is resampled at a fixed rate (50 Hz by
default, linear interpolation) from first motion until the last waypoint is reached (within
its acceptance radius, 0.5 m by default) or, if it never is, until the closest approach to
it; mean, std and max are taken over those samples. Pure arrays in, arrays out: ``hexlink
report`` applies it to a log's track (:mod:`hexlink.report`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hexlink.metrics import OffsetSummary, polyline_distance, summarize_offsets

__all__ = [
    "DEFAULT_ACCEPTANCE_RADIUS_M",
    "DEFAULT_MOTION_THRESHOLD_M",
    "DEFAULT_RATE_HZ",
    "OffsetTrace",
    "first_motion_index",
    "reach_indices",
    "resample_track",
    "trajectory_offsets",
]

DEFAULT_RATE_HZ = 50.0
DEFAULT_ACCEPTANCE_RADIUS_M = 0.5
DEFAULT_MOTION_THRESHOLD_M = 0.1  # above GPS/EKF jitter at rest, far below any mission leg


@dataclass(frozen=True)
class OffsetTrace:
    """Offset samples of one flight.

    Attributes
    ----------
    time_s : (S,) array, s, the fixed-rate sample times (log clock, as Flight.time_s).
    offset_m : (S,) array, m, distance to the mission polyline at each sample.
    position_ned_m : (S, 3) array, m, the resampled track.
    polyline_ned_m : (W + 1, 3) array, m, the start then the W waypoints.
    reached_last : bool, whether the last waypoint came within its acceptance radius
        (False: the window ends at the closest approach).
    summary : OffsetSummary, mean, std and max in m.
    """

    time_s: np.ndarray
    offset_m: np.ndarray
    position_ned_m: np.ndarray
    polyline_ned_m: np.ndarray
    reached_last: bool
    summary: OffsetSummary


def first_motion_index(position_ned_m: np.ndarray,
                       threshold_m: float = DEFAULT_MOTION_THRESHOLD_M) -> int | None:
    """Index of the last sample at rest before the vehicle first moves away.

    The vehicle has moved once it is more than ``threshold_m`` from its first position;
    the departure began where the distance from that position last stopped growing, so a
    clean departure starts exactly at its last resting sample and jitter cannot start the
    window early.

    Parameters
    ----------
    position_ned_m : (N, 3) array, m.
    threshold_m : float, m.

    Returns
    -------
    int index into the samples, or None if the vehicle never moved that far.
    """
    distance = np.linalg.norm(position_ned_m - position_ned_m[0], axis=1)
    moved = np.flatnonzero(distance > threshold_m)
    if moved.size == 0:
        return None
    k = int(moved[0])
    while k > 0 and distance[k - 1] < distance[k]:
        k -= 1
    return k


def reach_indices(position_ned_m: np.ndarray, waypoints_ned_m: np.ndarray,
                  radii_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """When each waypoint is reached, in mission order.

    Waypoint i is searched for from the sample where waypoint i-1 was reached, so a
    mission that returns to its start is not "finished" at take-off. A waypoint never
    within its radius counts at its closest approach.

    Parameters
    ----------
    position_ned_m : (N, 3) array, m.
    waypoints_ned_m : (W, 3) array, m.
    radii_m : (W,) array, m, acceptance radii.

    Returns
    -------
    indices : (W,) int array into the samples.
    reached : (W,) bool array, True where the waypoint came within its radius.
    """
    indices = np.zeros(len(waypoints_ned_m), dtype=int)
    reached = np.zeros(len(waypoints_ned_m), dtype=bool)
    current = 0
    for i, (waypoint, radius) in enumerate(zip(waypoints_ned_m, radii_m)):
        distance = np.linalg.norm(position_ned_m[current:] - waypoint, axis=1)
        inside = np.flatnonzero(distance <= radius)
        reached[i] = inside.size > 0
        current += int(inside[0]) if reached[i] else int(np.argmin(distance))
        indices[i] = current
    return indices, reached


def resample_track(time_s: np.ndarray, position_ned_m: np.ndarray, start_s: float,
                   rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation of a track at ``rate_hz`` from ``start_s`` to its last sample.

    Parameters
    ----------
    time_s : (N,) increasing array, s.
    position_ned_m : (N, 3) array, m.
    start_s : float, s, first sample time (within the track).
    rate_hz : float, Hz.

    Returns
    -------
    (S,) times in s and (S, 3) positions in m.
    """
    count = math.floor((time_s[-1] - start_s) * rate_hz + 1e-9) + 1
    times = start_s + np.arange(count) / rate_hz
    positions = np.column_stack([np.interp(times, time_s, position_ned_m[:, axis])
                                 for axis in range(3)])
    return times, positions


def trajectory_offsets(time_s: np.ndarray, position_ned_m: np.ndarray,
                       waypoints_ned_m: np.ndarray, radii_m: np.ndarray, *,
                       rate_hz: float = DEFAULT_RATE_HZ,
                       motion_threshold_m: float = DEFAULT_MOTION_THRESHOLD_M) -> OffsetTrace | None:
    """The offset of a track from its mission (docs/missions.md#offset).

    Parameters
    ----------
    time_s : (N,) increasing array, s.
    position_ned_m : (N, 3) array, NED m, in the waypoints' frame.
    waypoints_ned_m : (W, 3) array, NED m, W >= 1.
    radii_m : (W,) array, m, acceptance radii.
    rate_hz : float, Hz, fixed sampling rate of the offset.
    motion_threshold_m : float, m, how far the vehicle must go to count as moving.

    Returns
    -------
    OffsetTrace, or None when the track has fewer than two samples or never moves.
    """
    if len(time_s) < 2 or len(waypoints_ned_m) == 0:
        return None
    start = first_motion_index(position_ned_m, motion_threshold_m)
    if start is None:
        return None
    times, positions = resample_track(time_s, position_ned_m, float(time_s[start]), rate_hz)
    indices, reached = reach_indices(positions, waypoints_ned_m, radii_m)
    end = int(indices[-1]) + 1
    polyline = np.vstack([position_ned_m[start], waypoints_ned_m])
    offsets = polyline_distance(positions[:end], polyline)
    summary = summarize_offsets(offsets)
    if summary is None:  # not reached: the window holds at least its first sample
        return None
    return OffsetTrace(times[:end], offsets, positions[:end], polyline, bool(reached[-1]), summary)
