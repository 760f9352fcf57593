"""The papers' figure of merit: trajectory offset from the mission polyline.

docs/missions.md#offset: the offset of a sample is the distance from the vehicle to the nearest
point of the polyline through the mission's waypoints (start included); a run reports the
mean, standard deviation and maximum over samples taken at a fixed rate from first motion
until the last waypoint is reached.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["OffsetSummary", "polyline_distance", "summarize_offsets"]


@dataclass(frozen=True)
class OffsetSummary:
    """Offset statistics in metres."""

    mean: float
    std: float
    max: float

    def as_dict(self) -> dict:
        return {"mean": self.mean, "std": self.std, "max": self.max}


def polyline_distance(points_m: np.ndarray, polyline_m: np.ndarray) -> np.ndarray:
    """Distance of each point to the nearest point of a polyline.

    Parameters
    ----------
    points_m : (N, 3) array, metres
    polyline_m : (M, 3) array, metres, M >= 1 vertices in flight order

    Returns
    -------
    (N,) array of distances in metres.
    """
    points = np.atleast_2d(np.asarray(points_m, dtype=float))
    vertices = np.atleast_2d(np.asarray(polyline_m, dtype=float))
    if len(vertices) == 1:
        return np.linalg.norm(points - vertices[0], axis=1)
    a = vertices[:-1]  # (S, 3) segment starts
    ab = vertices[1:] - a  # (S, 3)
    length2 = np.einsum("ij,ij->i", ab, ab)
    length2 = np.where(length2 > 0.0, length2, 1.0)  # zero-length segment: its start point
    best = np.full(len(points), np.inf)
    # Loop over segments (few), vectorised over samples (many).
    for start, seg, l2 in zip(a, ab, length2):
        rel = points - start
        t = np.clip(rel @ seg / l2, 0.0, 1.0)
        dist = np.linalg.norm(rel - t[:, None] * seg, axis=1)
        np.minimum(best, dist, out=best)
    return best


def summarize_offsets(offsets_m: np.ndarray) -> OffsetSummary | None:
    """Mean, population std and max of offset samples; None for no samples."""
    values = np.asarray(offsets_m, dtype=float)
    if values.size == 0:
        return None
    return OffsetSummary(float(values.mean()), float(values.std()), float(values.max()))
