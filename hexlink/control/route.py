"""The polyline a trajectory loop flies: where the vehicle started plus its waypoints.

Shared by both planar trajectory loops. A :class:`Route` is a value built once per mission;
loops keep their progress (the index of the vertex they fly to) in their own memory.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from hexlink.flight_plan import Waypoint
from hexlink.geometry import Vec3
from hexlink.pickling import reduce_by_init

__all__ = ["DEFAULT_ACCEPTANCE_RADIUS_M", "Leg", "Route", "build_route"]

DEFAULT_ACCEPTANCE_RADIUS_M = 0.5

Leg = tuple[Vec3, Vec3, float]  # start (NED m), unit direction, length (m)


@dataclass(frozen=True)
class Route:
    """Vertices in flight order (vertex 0 = start), with each vertex's waypoint settings.

    ``yaw_rad[i]`` None keeps the heading in force; ``radius_m[i]`` is the acceptance
    radius; ``hold_s[i]`` the time to wait at the vertex; ``speed_mps[i]`` the cruise speed
    on the leg that ends at vertex i (None: the loop's default). ``take_off`` True: vertex 1
    is the take-off point, where the vehicle stands on the ground at the start
    (:func:`build_route`), and every loop's arrival test passes it at once
    (:func:`hexlink.control.arrival.inside_radius`).
    """

    vertices: tuple[Vec3, ...]
    yaw_rad: tuple[float | None, ...]
    radius_m: tuple[float, ...]
    hold_s: tuple[float, ...]
    speed_mps: tuple[float | None, ...]
    seq: tuple[int, ...]
    yaw_goal_rad: tuple[float | None, ...] = ()  # heading in force at each vertex
    legs: tuple[Leg, ...] = ()  # the leg ending at each vertex
    take_off: bool = False  # vertex 1 is the take-off point (the docstring)

    def __post_init__(self) -> None:
        goals: list[float | None] = []
        current: float | None = None
        for yaw in self.yaw_rad:
            current = yaw if yaw is not None else current
            goals.append(current)
        object.__setattr__(self, "yaw_goal_rad", tuple(goals))
        # Legs are asked for at every control step: compute them once.
        legs: list[Leg] = [(self.vertices[0], (0.0, 0.0, 0.0), 0.0)]
        legs += [self._compute_leg(i) for i in range(1, len(self.vertices))]
        object.__setattr__(self, "legs", tuple(legs))

    @property
    def last(self) -> int:
        return len(self.vertices) - 1

    def leg(self, index: int) -> Leg:
        """Start, unit direction and length of the leg that ends at vertex ``index``."""
        return self.legs[index]

    def _compute_leg(self, index: int) -> Leg:
        a = self.vertices[index - 1]
        b = self.vertices[index]
        dn, de, dd = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        length = math.sqrt(dn * dn + de * de + dd * dd)
        if length < 1e-9:
            return a, (0.0, 0.0, 0.0), 0.0
        return a, (dn / length, de / length, dd / length), length

    def __reduce__(self) -> tuple[type, tuple]:
        return reduce_by_init(self)  # picklable when compiled (hexlink.pickling)


def build_route(
    start_ned_m: Sequence[float],
    waypoints: Sequence[Waypoint],
    default_radius_m: float = DEFAULT_ACCEPTANCE_RADIUS_M,
) -> Route:
    """The route from ``start_ned_m`` through ``waypoints``.

    A first waypoint on the ground (not a landing) near a start on the ground (both within
    :data:`GROUND_START_HEIGHT_M` of it, at most :data:`GROUND_START_RADIUS_M` apart
    horizontally) is the take-off point, which is where the vehicle stands: the route
    starts there rather than sending a landed vehicle across the ground to it. A vehicle
    flying on an estimate believes it stands up to the GPS's error away from the mission's
    home (PX4 sets home where the estimate is at arming for the same reason).

    The take-off point, unless it asks for a tilt, is arrived at once (``Route.take_off``): a landed vehicle cannot move
    along the ground to a point its estimate puts it a GPS error from, nor turn on the spot
    to a heading the waypoint asks for (the plants' ground holds it, as friction holds a
    real one); it leaves it by climbing to the next waypoint. A start exactly on the first
    waypoint is the same case, so flown on the truth nothing changes but the flag."""
    vertices = [_vec3(start_ned_m)]
    yaw: list[float | None] = [None]
    radius = [default_radius_m]
    hold = [0.0]
    speed: list[float | None] = [None]
    seq = [-1]
    take_off = False
    for i, wp in enumerate(waypoints):
        position = _vec3(wp.position_ned_m)
        if i == 0 and not wp.landing and _take_off_point(vertices[0], position):
            # A pose item's tilt (seed 001's roll and pitch) is a pose to fly to, not a
            # take-off: it is arrived at by radius and attitude, from where the vehicle stands.
            take_off = wp.roll_rad == 0.0 and wp.pitch_rad == 0.0
            position = vertices[0]
        vertices.append(position)
        yaw.append(wp.yaw_rad)
        radius.append(wp.acceptance_radius_m or default_radius_m)
        hold.append(wp.hold_s)
        speed.append(wp.speed_mps)
        seq.append(wp.seq)
    return Route(tuple(vertices), tuple(yaw), tuple(radius), tuple(hold), tuple(speed), tuple(seq),
                 take_off=take_off)


GROUND_START_HEIGHT_M = 0.5
"""How high above the ground (m) a start and a first waypoint may be to count as on it."""
GROUND_START_RADIUS_M = 5.0
"""How far apart (m, horizontally) a start and a first waypoint on the ground may be for the
waypoint to be taken as the take-off point: beyond a GPS's error, short of a mission leg."""


def _take_off_point(start: Vec3, first: Vec3) -> bool:
    """``first`` is the take-off point at ``start`` (:func:`build_route`), the same point
    included."""
    if start[2] < -GROUND_START_HEIGHT_M or first[2] < -GROUND_START_HEIGHT_M:
        return False
    dn, de = first[0] - start[0], first[1] - start[1]
    return dn * dn + de * de <= GROUND_START_RADIUS_M * GROUND_START_RADIUS_M


def _vec3(v: Sequence[float]) -> Vec3:
    if len(v) != 3:
        raise ValueError(f"a route vertex needs three NED coordinates, got {len(v)}")
    return float(v[0]), float(v[1]), float(v[2])
