"""Follow Me, pure: FOLLOW_TARGET decoded, the target's track smoothed, and where the vehicle
flies to follow it (no clock, no socket: the times are passed in).

After PX4's AUTO.FOLLOW_TARGET (flight task ``AutoFollowTarget`` and its
``TargetEstimator``), in our own words and our own filter.

The message (FOLLOW_TARGET, 144)
--------------------------------
``lat``/``lon`` (degE7) and ``alt`` (m AMSL) are used when ``est_capabilities`` bit 0 (POS)
is set, ``vel`` (NED m/s) when bit 1 (VEL) is; a message without a usable position is
ignored (its reason said), a velocity that is not finite and within 50 m/s is not used.
MAVSDK's FollowMe sets POS only and sends once a second, and only while the vehicle's
HEARTBEAT shows AUTO.FOLLOW_TARGET (so the switch needs no target yet).

The estimate (:class:`TargetEstimator`)
---------------------------------------
A position-velocity (alpha-beta) tracker: each report moves the position predicted from
the last estimate towards the one reported by the weight ``1 - FLW_TGT_RS`` (at least
:data:`MIN_WEIGHT`: 0 takes each report as it is, larger values smooth more and lag more,
PX4's sense of the parameter); the velocity is the reported one blended the same way, or,
without one, follows the residual with the matching gain ``w^2 / (2 - w)`` over the time
between reports. Between reports the position is extrapolated with the velocity. A report
that lands :data:`JUMP_M` beyond where the target could have gone starts afresh. The track
is kept on the vehicle's clock (sim time), so that the target's speed is the one the
vehicle has to fly; no report for :data:`STALE_S` (PX4's 3 s) of the ground-station clock
means the target is lost (:mod:`hexlink.vehicle.follow_me` judges it), and the next report
starts afresh.

Where to fly (:class:`FollowGeometry`)
--------------------------------------
- The vehicle keeps ``FLW_TGT_DST`` from the target horizontally, on the side the follow
  angle ``FLW_TGT_FA`` gives from the target's course (0 in front, 90 to its right, 180,
  PX4's default, behind). The course is the target's velocity's direction once it moves
  faster than :data:`MOVING_MPS`; a still target keeps the angle the vehicle is at.
- The vehicle's bearing from the target (the orbit angle) moves towards that side at no
  more than ``FLW_TGT_MAX_VEL`` along the circle (``FLW_TGT_MAX_VEL / FLW_TGT_DST`` rad/s):
  PX4's limit on how fast it circles the target. 0 keeps the bearing it starts with.
- Height ``FLW_TGT_HT`` above home for ``FLW_TGT_ALT_M`` 0 (2D) and 1 (terrain: hexlink's
  ground is flat at home, so the same), above the target for 2 (3D).
- As PX4, horizontal following waits while the vehicle is more than :data:`CLIMB_FIRST_M`
  off the follow height (it climbs or descends first, where it is).
- The point is led by how far the loops trail a point moving at the target's speed, so
  that flying to a point that moves the vehicle keeps the distance instead of trailing:
  on the planar airframe the distance the path loop needs to brake from that speed
  (``v^2 / (2 BRAKE)``, :data:`hexlink.vehicle.sticks.BRAKE_MPS2`) plus its lag
  (:data:`FOLLOW_LAG_S`), on the omni-hex its loops' lag (:data:`OMNI_FOLLOW_LAG_S`);
  measured, as the loops' laws are theirs.
- The heading faces the target (beyond 1 m of it).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

from hexlink.flight_plan import Waypoint
from hexlink.geometry import Vec3, geodetic_to_ned
from hexlink.vehicle.sticks import BRAKE_MPS2, OMNI_LAG_S, TARGET_RADIUS_M

__all__ = [
    "CLIMB_FIRST_M",
    "FOLLOW_LAG_S",
    "JUMP_M",
    "MIN_WEIGHT",
    "MOVING_MPS",
    "OMNI_FOLLOW_LAG_S",
    "STALE_S",
    "FollowGeometry",
    "FollowSettings",
    "TargetEstimator",
    "TargetFix",
    "target_fix",
]

STALE_S = 3.0
"""No report for this long (s) means the target is lost (PX4's TargetEstimator: 3 s)."""
MIN_WEIGHT = 0.05
"""Smallest weight a report gets (FLW_TGT_RS = 1 still follows, slowly)."""
MOVING_MPS = 0.3
"""The target's course is known above this speed (m/s): PX4 takes 0.1 m/s from its
filter; ours is estimated from reports a second apart and needs the margin."""
JUMP_M = 100.0
"""A report this far (m) beyond where the target could have gone restarts the estimate
from it: a target that jumped (a new sender, a wild fix) is not blended with the old one."""
CLIMB_FIRST_M = 3.0
"""Horizontal following waits while the vehicle is this far (m) off the follow height."""
FOLLOW_LAG_S = 0.55
"""How far behind a moving point the loops fly, beyond the braking distance (s of the
point's speed): measured with the path loop on the planar airframe, whose reference trails
a point moving at v by about ``0.55 v + v^2 / (2 BRAKE)`` (0.96 m at 1 m/s, 2.7 m at 2 m/s)."""
OMNI_FOLLOW_LAG_S = OMNI_LAG_S
"""The omni-hex's loops' lag behind a moving point (:data:`hexlink.vehicle.sticks.OMNI_LAG_S`)."""

_MAX_SPEED_MPS = 50.0
_MAX_DISTANCE_M = 1.0e6
_MIN_DT_S = 0.05  # reports closer together than this give the velocity nothing
_MAX_STEP_S = 0.1
_FACE_M = 1.0  # the heading faces the target beyond this horizontal distance
_POS, _VEL = 1, 2  # est_capabilities bits


class TargetFix(NamedTuple):
    """One report: position NED (m, about the local origin) and velocity (m/s), or None."""

    position_ned_m: Vec3
    velocity_ned_mps: Vec3 | None


def _finite(value: object, limit: float) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value) and abs(value) <= limit


def target_fix(msg: Any, home: tuple[float, float, float]) -> TargetFix | str:
    """A FOLLOW_TARGET as a :class:`TargetFix` about ``home`` (lat_deg, lon_deg, alt_amsl_m),
    or why it is ignored (module docstring)."""
    caps = int(msg.est_capabilities)
    if not caps & _POS:
        return "it has no position (est_capabilities bit 0 is clear)"
    lat, lon, alt = msg.lat / 1e7, msg.lon / 1e7, msg.alt
    if not (_finite(lat, 90.0) and _finite(lon, 180.0) and _finite(alt, 1.0e5)):
        return "its position is not a finite point"
    n, e, d = geodetic_to_ned(lat, lon, float(alt), home)
    if not all(_finite(v, _MAX_DISTANCE_M) for v in (n, e, d)):
        return "its position is not a point about home"
    velocity: Vec3 | None = None
    if caps & _VEL:
        vel = tuple(msg.vel)
        if len(vel) == 3 and all(_finite(v, _MAX_SPEED_MPS) for v in vel):
            velocity = (float(vel[0]), float(vel[1]), float(vel[2]))
    return TargetFix((n, e, d), velocity)


class TargetEstimator:
    """The target's track from its reports (module docstring, "The estimate"), on one clock
    (the vehicle's: sim time); when the target counts as lost is the caller's to say."""

    def __init__(self) -> None:
        self.time_s: float | None = None  # of the last report taken; None: no target
        self._p = [0.0, 0.0, 0.0]
        self._v = [0.0, 0.0, 0.0]

    def reset(self) -> None:
        """Forget the target: the next report starts afresh."""
        self.time_s = None

    def age_s(self, time_s: float) -> float:
        """Seconds since the last report (inf without one)."""
        return math.inf if self.time_s is None else max(0.0, time_s - self.time_s)

    def update(self, fix: TargetFix, time_s: float, responsiveness: float) -> None:
        """Take a report at ``time_s`` with FLW_TGT_RS = ``responsiveness``."""
        z, v_m = fix.position_ned_m, fix.velocity_ned_mps
        if (self.time_s is None or time_s < self.time_s
                or math.dist(self._p, z) > JUMP_M + _MAX_SPEED_MPS * self.age_s(time_s)):
            self._p = list(z)
            self._v = list(v_m) if v_m is not None else [0.0, 0.0, 0.0]
            self.time_s = time_s
            return
        dt = time_s - self.time_s
        rs = responsiveness if math.isfinite(responsiveness) else 0.0
        w = min(1.0, max(MIN_WEIGHT, 1.0 - rs))
        gain = w * w / (2.0 - w) / dt if dt >= _MIN_DT_S else 0.0
        for i in range(3):
            predicted = self._p[i] + self._v[i] * dt
            residual = z[i] - predicted
            self._p[i] = predicted + w * residual
            if v_m is not None:
                self._v[i] += w * (v_m[i] - self._v[i])
            else:
                self._v[i] += gain * residual
        speed = math.sqrt(sum(c * c for c in self._v))
        if speed > _MAX_SPEED_MPS:
            self._v = [c * _MAX_SPEED_MPS / speed for c in self._v]
        self.time_s = time_s

    def estimate(self, time_s: float) -> tuple[Vec3, Vec3] | None:
        """(position, velocity) NED at ``time_s``, or None without a target."""
        if self.time_s is None:
            return None
        tau = self.age_s(time_s)
        p = (self._p[0] + self._v[0] * tau, self._p[1] + self._v[1] * tau, self._p[2] + self._v[2] * tau)
        return p, (self._v[0], self._v[1], self._v[2])


class FollowSettings(NamedTuple):
    """The FLW_TGT_* parameters in SI units and radians (module docstring)."""

    height_m: float = 8.0
    distance_m: float = 8.0
    angle_rad: float = math.pi
    responsiveness: float = 0.1
    altitude_mode: int = 0
    max_tangential_mps: float = 5.0


class FollowGeometry:
    """Where to fly to follow the target (module docstring, "Where to fly"); explicit memory.

    Parameters
    ----------
    lag_s : float
        The loops' lag behind a moving point (s of its speed): :data:`FOLLOW_LAG_S` or
        :data:`OMNI_FOLLOW_LAG_S`.
    braking : bool
        The loops also trail by their braking distance (the planar path loop's profile).
    """

    def __init__(self, lag_s: float = FOLLOW_LAG_S, braking: bool = True) -> None:
        self.lag_s = lag_s
        self.braking = braking
        self._bearing: float | None = None  # from the target to the vehicle, rad from north
        self._hold_ne: tuple[float, float] | None = None  # while the height comes first
        self._yaw: float | None = None
        self._time_s: float | None = None

    def reset(self) -> None:
        """Start again at the next step (the mode was entered, the target found again)."""
        self.__init__(self.lag_s, self.braking)  # type: ignore[misc]

    def step(self, target_p: Vec3, target_v: Vec3, vehicle_p: Vec3, now_s: float,
             settings: FollowSettings) -> Waypoint:
        """The waypoint that follows a target at ``target_p`` moving at ``target_v`` (NED)
        for a vehicle at ``vehicle_p``, at ``now_s`` (sim time)."""
        tn, te, td = target_p
        vn, ve = target_v[0], target_v[1]
        n, e, d = vehicle_p
        dt = 0.0 if self._time_s is None else min(max(now_s - self._time_s, 0.0), _MAX_STEP_S)
        self._time_s = now_s
        distance = max(settings.distance_m, 0.1)
        if self._bearing is None:
            self._bearing = math.atan2(e - te, n - tn) if math.hypot(e - te, n - tn) > 0.5 else 0.0
        speed = math.hypot(vn, ve)
        if speed > MOVING_MPS:
            wanted = math.atan2(ve, vn) + settings.angle_rad
            turn = math.remainder(wanted - self._bearing, 2.0 * math.pi)
            most = max(settings.max_tangential_mps, 0.0) / distance * dt
            self._bearing = math.remainder(self._bearing + min(max(turn, -most), most), 2.0 * math.pi)
        down = (td if settings.altitude_mode == 2 else 0.0) - settings.height_m
        down = min(down, 0.0)
        if abs(down - d) > CLIMB_FIRST_M:
            if self._hold_ne is None:
                self._hold_ne = (n, e)
            pn, pe = self._hold_ne
        else:
            self._hold_ne = None
            lead = self.lag_s + (speed / (2.0 * BRAKE_MPS2) if self.braking else 0.0)
            pn = tn + distance * math.cos(self._bearing) + vn * lead
            pe = te + distance * math.sin(self._bearing) + ve * lead
        if math.hypot(tn - n, te - e) > _FACE_M:
            self._yaw = math.atan2(te - e, tn - n)
        cruise = min(15.0, max(2.0, 1.5 * speed + 1.0))
        return Waypoint((pn, pe, down), yaw_rad=self._yaw, acceptance_radius_m=TARGET_RADIUS_M,
                        speed_mps=cruise, seq=-1)
