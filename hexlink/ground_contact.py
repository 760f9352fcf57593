"""Ground contact: a vehicle is down when it behaves like one that stands on something.

A vehicle flying on an estimate may touch the ground while its estimate still puts it half
a metre up (the barometer's drift and the GPS's correlated height error do that), so a
descent judged by the estimated height alone never ends: the vehicle sits on the ground
pushing down towards a waypoint it believes is below it. What does show that it is down is
how it behaves: its motors push well under its weight and yet it does not move. That is
PX4's multicopter land detector (``MulticopterLandDetector``: its three stages, ground
contact, maybe landed and landed, and its LNDMC_* thresholds); the rule here is ours, in its
spirit, with the thresholds our controllers need (below).

The stages (:func:`contact_step`), each entered once its evidence has held for
:data:`STAGE_S`, a third of :data:`TRIGGER_TIME_S` (PX4's LNDMC_TRIG_TIME, 1 s):

1. ground contact: the commanded collective thrust at most :data:`LOW_THRUST_FRACTION` of
   the hover thrust (pushing), or the estimate within :func:`ground_band_m` of the ground
   (:data:`GROUND_BAND_M`, or 2 sigma of the filter's height if wider; resting: then each
   stage takes a third of :data:`BAND_TRIGGER_TIME_S`); and the
   vertical speed at most :data:`MAX_CLIMB_RATE_MPS` (LNDMC_Z_VEL_MAX) and the horizontal
   speed at most :data:`MAX_HORIZONTAL_SPEED_MPS` (LNDMC_XY_VEL_MAX);
2. maybe landed: ground contact, and roll and pitch rates at most :data:`MAX_ROTATION_RADPS`
   (LNDMC_ROT_MAX, 20 deg/s);
3. landed: maybe landed, held for a further :data:`STAGE_S`.

Ground contact lost is "airborne" at once, and rotation lost drops back to ground contact at
once, without blocking (as PX4's stages). From maybe landed on, the vertical-speed and
rotation limits widen by :data:`WIDENING` (2.5, PX4's factor): on the ground the estimate's
vertical speed is disturbed by the propellers and by the filter settling after the impact.

Why 0.8 of hover and not PX4's 0.3 of its throttle range: PX4's position controller idles
its thrust once it suspects contact, ours do not; after touchdown on an estimate 0.5 m high
they command 0.55-0.78 of hover (``path``, ``lelkov``, ``stabilize``) or wind down to
0.31 (``px4``). In free air a thrust of 0.8 of the weight accelerates the vehicle down at
0.2 g, which carries its vertical speed past the 0.25 m/s limit in 0.13 s, far short of the
second the stages need: the evidence can only hold for that long on a support. The ground
band is the other case: an estimate that puts the vehicle on the ground while it lands short
of its waypoint (``lelkov``'s sloped final leg on paper test 4, sensor seed 2, touched down
1.5 m before it): its controller then holds the height at hover thrust, and the plant holds a
vehicle its rotors do not lift, level and still, so it could not move on. Its estimated speed
stays near 0.3 m/s there (the touchdown's stop is not in the IMU samples), above the land
detector's 0.3 m/s band, within LNDMC_XY_VEL_MAX. A vehicle can be in that band in flight
too (``px4`` skims the ground for the last second of its sloped final leg on test 4 in
truth mode, 0.6 m short of the waypoint at 0.4 m/s, and then reaches it), so resting takes
:data:`BAND_TRIGGER_TIME_S`, as PX4 falls back to 8 s of evidence where it has less to go by.

Once maybe landed on a descent onto a ground waypoint the rotors idle
(:func:`touchdown_thrusts`), as PX4's position controller stops correcting at ground contact:
a law that touched down short of its waypoint would otherwise drag the vehicle along the
ground towards it (``lelkov`` on paper test 4 on its filter, faster than
:data:`MAX_HORIZONTAL_SPEED_MPS`), ending the stages each time before landed.

Two users, one rule:

* :func:`touchdown_step` (and :func:`touchdown_info`, which marks a controller's step done
  by it): the arrival at the last vertex of a route on the ground (a
  mission's final ground waypoint, a landing): arrived once landed by the stages (and its
  hold, if any, waited out there), not by the estimated position. The in-process runner (``sim.closed_loop``) and the companion's
  control step (:func:`hexlink.controllers.control_step`) call it after every controller
  step, so a flight ends the same way in-process and in the SITL pair.
* :class:`hexlink.vehicle.land_detector.LandDetector`: on the ground by its height test or,
  while the vehicle is flown onto the ground (PX4's ground contact likewise needs a
  commanded descent), by these stages; that is what disarms it after the landing.

Pure: explicit inputs (SI units, NED), immutable memory (:class:`ContactMemory`), no clock.
Only airframes whose rotors all push along the body's z axis have a collective thrust to
compare with their weight (:func:`hover_thrust_n`: the planar hex); the omni-hex's tilted,
reversible rotors have none, and for it the land detector's rule is off. A descent onto a
ground waypoint compares what the rotors lift instead (:class:`Lift`, :func:`touchdown_lift`):
for the omni the upward (NED) component of the force its six rotors' thrusts give, over its
weight. An omni whose long final step to a landing meets the ground short of the waypoint
(paper test 4 with a 10 % heavier plant: 1.9 m short, the integral not yet built up), or
that stands on the ground while its estimate puts it 0.4 m up (paper test 4 on its filter,
sensor seed 0), is held there by the ground and would otherwise wait for ever.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

from hexlink.airframe import Airframe, PlanarHexParams
from hexlink.control.omni_allocation import gamma_frd
from hexlink.control.route import Route
from hexlink.geometry import Vec3, quat_rotate
from hexlink.mission.feasibility import GROUND_LEVEL_M
from hexlink.state import VehicleState

__all__ = [
    "AIRBORNE",
    "BAND_STAGE_S",
    "BAND_TRIGGER_TIME_S",
    "CONTACT_START",
    "GROUND_BAND_M",
    "GROUND_CONTACT",
    "HEIGHT_SIGMAS",
    "IDLE_STAGE",
    "LANDED",
    "LOW_THRUST_FRACTION",
    "MAX_CLIMB_RATE_MPS",
    "MAX_HORIZONTAL_SPEED_MPS",
    "MAX_ROTATION_RADPS",
    "MAYBE_LANDED",
    "STAGE_S",
    "TRIGGER_TIME_S",
    "WIDENING",
    "ContactMemory",
    "Lift",
    "contact_step",
    "ground_band_m",
    "hover_thrust_n",
    "onto_ground_vertex",
    "touchdown_info",
    "touchdown_lift",
    "touchdown_step",
    "touchdown_thrusts",
]

AIRBORNE = 0
GROUND_CONTACT = 1
MAYBE_LANDED = 2
LANDED = 3

GROUND_BAND_M = 0.15
"""An estimate within this of down = 0 is on the ground's height (the land detector's band),
at least (:func:`ground_band_m`)."""
HEIGHT_SIGMAS = 2.0
"""The band is at least this many of the filter's vertical 1-sigma (:func:`ground_band_m`)."""
IDLE_STAGE = MAYBE_LANDED
"""From this stage on, a descent onto a ground vertex idles its rotors (:func:`touchdown_thrusts`)."""
LOW_THRUST_FRACTION = 0.8
"""Commanded collective thrust at most this share of the hover thrust (module docstring)."""
MAX_CLIMB_RATE_MPS = 0.25
"""Vertical speed, m/s, at most this (PX4's LNDMC_Z_VEL_MAX default)."""
MAX_HORIZONTAL_SPEED_MPS = 1.5
"""Horizontal speed, m/s, at most this (PX4's LNDMC_XY_VEL_MAX default)."""
MAX_ROTATION_RADPS = math.radians(20.0)
"""Roll and pitch rate (the norm), rad/s, at most this (PX4's LNDMC_ROT_MAX default)."""
WIDENING = 2.5
"""From maybe landed on, the vertical-speed and rotation limits are this many times wider."""
TRIGGER_TIME_S = 1.0
"""Airborne to landed when every condition holds throughout (PX4's LNDMC_TRIG_TIME default)."""
STAGE_S = TRIGGER_TIME_S / 3.0
"""Each stage's share of :data:`TRIGGER_TIME_S`, s."""
BAND_TRIGGER_TIME_S = 8.0
"""Airborne to landed on the resting evidence alone (PX4's 8 s minimum-thrust fallback)."""
BAND_STAGE_S = BAND_TRIGGER_TIME_S / 3.0
"""Each stage's share of :data:`BAND_TRIGGER_TIME_S`, s."""

_NOT_STARTED = -1.0  # since_s while no evidence holds (sim time starts at 0)


class ContactMemory(NamedTuple):
    """The stage (:data:`AIRBORNE` .. :data:`LANDED`) and ``since_s``: when the current stage
    was entered, or (airborne) when the ground-contact evidence began (negative: it does not
    hold)."""

    stage: int
    since_s: float


CONTACT_START = ContactMemory(AIRBORNE, _NOT_STARTED)
"""The memory of a vehicle not (yet) seen on anything."""


def ground_band_m(height_sigma_m: float = 0.0) -> float:
    """How far above down = 0 an estimate may be and still be on the ground's height, m:
    :data:`GROUND_BAND_M`, or :data:`HEIGHT_SIGMAS` times ``height_sigma_m`` (the filter's
    vertical position 1-sigma, sqrt(P_dd), EKF2's ``epv``; 0 on the truth) if that is wider.

    Why it follows the filter: an estimate that puts the vehicle 0.3 m up while its filter
    is only sure of its height to 0.26 m (paper test 4, omni, on the barometer and the GPS)
    cannot tell standing from hovering a hand's width up, and the height test must not claim
    more than the filter knows. PX4's land detector does not judge contact by the estimated
    height at all (``MulticopterLandDetector::_get_ground_contact_state``: thrust, commanded
    descent and no motion; a height only from a range finder), for the same reason. At 2
    sigma a consistent filter's height error on the ground is inside the band 95 % of the
    time; the rest of the resting evidence (no vertical motion, slow, level, for
    :data:`BAND_TRIGGER_TIME_S`) is what keeps it from being a claim about flight. On the
    truth the band is the fixed 0.15 m, as before."""
    band = HEIGHT_SIGMAS * height_sigma_m
    return band if band > GROUND_BAND_M else GROUND_BAND_M


def contact_step(memory: ContactMemory, now_s: float, thrust_fraction: float, down_m: float,
                 velocity_ned_mps: Sequence[float], body_rates_radps: Sequence[float],
                 height_sigma_m: float = 0.0) -> ContactMemory:
    """One sample of the stages (module docstring).

    Parameters
    ----------
    memory : the last sample's memory (:data:`CONTACT_START` at first)
    now_s : the sample's time, s
    thrust_fraction : commanded collective thrust over the hover thrust (the weight)
    down_m : the estimated NED down position, m (the ground is at 0)
    velocity_ned_mps : (vn, ve, vd), m/s, as the vehicle knows it (its estimate)
    body_rates_radps : (p, q, r), rad/s
    height_sigma_m : the filter's vertical position 1-sigma, m (0: the truth), which widens
        the ground band (:func:`ground_band_m`)
    """
    stage, since = memory
    widen = WIDENING if stage >= MAYBE_LANDED else 1.0
    vn, ve, vd = velocity_ned_mps[0], velocity_ned_mps[1], velocity_ned_mps[2]
    pushing = thrust_fraction <= LOW_THRUST_FRACTION
    contact = ((pushing or down_m > -ground_band_m(height_sigma_m)) and abs(vd) <= MAX_CLIMB_RATE_MPS * widen
               and vn * vn + ve * ve <= MAX_HORIZONTAL_SPEED_MPS * MAX_HORIZONTAL_SPEED_MPS)
    if not contact:
        return CONTACT_START
    stage_s = STAGE_S if pushing else BAND_STAGE_S
    if stage == AIRBORNE:
        if since < 0.0:
            return ContactMemory(AIRBORNE, now_s)
        return ContactMemory(GROUND_CONTACT, now_s) if now_s - since >= stage_s else memory
    p, q = body_rates_radps[0], body_rates_radps[1]
    limit = MAX_ROTATION_RADPS * widen
    if p * p + q * q > limit * limit:
        return ContactMemory(GROUND_CONTACT, now_s)  # rotating: maybe landed starts again
    if stage == LANDED or now_s - since < stage_s:
        return memory
    return ContactMemory(stage + 1, now_s)


def hover_thrust_n(airframe: Airframe) -> float | None:
    """The collective thrust, N, that holds ``airframe`` still: its weight, for an airframe
    whose rotors all push along body z (the planar hex); None for the omni-hex (the rule is
    off for it)."""
    if not isinstance(airframe, PlanarHexParams):
        return None
    return airframe.mass_kg * airframe.gravity_mps2


class Lift(NamedTuple):
    """What a descent's contact evidence compares: ``weight_n`` (N) and, for rotors that do not
    all push along body z, each rotor's force direction in the body (FRD unit vectors, one per
    rotor; None: the collective thrust is the lift, as on the planar hex)."""

    weight_n: float
    axes_frd: tuple[Vec3, ...] | None = None

    def fraction(self, thrusts_n: Sequence[float], quaternion: Sequence[float]) -> float:
        """The commanded lift over the weight: the collective thrust, or the upward NED
        component of the rotors' force at attitude ``quaternion`` (body to NED)."""
        axes = self.axes_frd
        if axes is None:
            collective = 0.0
            for thrust in thrusts_n:
                collective += thrust
            return collective / self.weight_n
        fx = fy = fz = 0.0
        for thrust, axis in zip(thrusts_n, axes):
            fx += thrust * axis[0]
            fy += thrust * axis[1]
            fz += thrust * axis[2]
        return -quat_rotate(quaternion, (fx, fy, fz))[2] / self.weight_n


def touchdown_lift(airframe: Airframe) -> Lift:
    """The :class:`Lift` of ``airframe``: its weight, and for the omni-hex the force columns of
    its allocation (seed 001's Gamma in FRD, rows 1-3)."""
    weight = airframe.mass_kg * airframe.gravity_mps2
    if isinstance(airframe, PlanarHexParams):
        return Lift(weight)
    gamma = gamma_frd(airframe.arm_m, airframe.torque_coeff / airframe.thrust_coeff)
    axes = tuple((gamma[0][i], gamma[1][i], gamma[2][i]) for i in range(len(gamma[0])))
    return Lift(weight, axes)


def onto_ground_vertex(route: Route, index: int) -> bool:
    """Whether vertex ``index`` is the route's last and on the ground (within
    :data:`hexlink.mission.feasibility.GROUND_LEVEL_M` of down = 0): the descent that ground
    contact ends.

    The horizontal position is not tested: a vehicle on the ground cannot move, and its
    estimate goes on wandering with the GPS's correlated error (seed 0 on paper test 4, px4:
    1.1-1.9 m from the waypoint while it stood still), so a horizontal test would keep it
    as stuck as the height test does. What keeps the rule to a descent is its evidence: a
    controller commands well under hover only while it wants to go down."""
    if index != len(route.vertices) - 1:
        return False
    return route.vertices[index][2] >= -GROUND_LEVEL_M


def touchdown_thrusts(memory: ContactMemory, route: Route, target_index: int,
                      thrusts_n: list[float]) -> list[float]:
    """The thrusts (N, one per rotor) to command after the controller asked for ``thrusts_n``
    on a step whose contact memory so far is ``memory``: zero (idle) once a descent onto the
    route's ground vertex ``target_index`` is maybe landed (:data:`IDLE_STAGE`), else
    ``thrusts_n``.

    Why: PX4's position controller stops correcting once the land detector reports ground
    contact in flight (``MulticopterPositionControl::Run``, ``flying_but_ground_contact``: an
    empty setpoint, a large downward acceleration so that no thrust is left, the integrals
    reset), and its landed stage is maybe landed held on with the motors idle (the comment
    in ``MulticopterLandDetector::_get_landed_state``). Our laws do not know of the ground: one
    that touched down short of its waypoint (an estimate a few centimetres high on a
    shallow final leg) goes on pulling towards it, and ``lelkov``'s backstepping law hops
    the vehicle along the ground faster than :data:`MAX_HORIZONTAL_SPEED_MPS`, which ends
    the stages before landed, again and again. Idling at maybe landed (the later of PX4's
    two points: our ground contact may rest on the height band alone) lets it settle, and
    the idle thrust is itself the pushing evidence, so landed follows a stage later. A false
    maybe landed in the air drops the vehicle, its vertical speed leaves the widened band at
    once and the law's thrust comes back at the next step (PX4's "twitch").

    The memory is the one before this step's sample (as PX4's controller acts on the last
    published land-detected state), so the evidence :func:`touchdown_step` then samples is
    that of the thrusts actually commanded."""
    if memory.stage >= IDLE_STAGE and onto_ground_vertex(route, target_index):
        return [0.0] * len(thrusts_n)
    return thrusts_n


def touchdown_step(memory: ContactMemory, route: Route, target_index: int, state: VehicleState,
                   thrusts_n: Sequence[float], lift: Lift | None,
                   height_sigma_m: float = 0.0) -> tuple[ContactMemory, bool]:
    """(memory, arrived): whether the controller flying ``route``, its target vertex
    ``target_index``, has arrived on the ground at it after commanding ``thrusts_n`` (N, one
    per rotor) on ``state`` (module docstring). ``lift``: :func:`touchdown_lift`; None (no
    lift to judge by): the resting evidence alone. ``height_sigma_m``: the filter's vertical
    1-sigma (0 on the truth; :func:`ground_band_m`).

    Arrived once landed by the stages and, if the vertex has a hold, landed for that long.
    Flying to any other vertex, the memory starts again.
    """
    if not onto_ground_vertex(route, target_index):
        return CONTACT_START, False
    # No lift to judge by: never "pushing", resting in the band is the only evidence.
    fraction = math.inf if lift is None else lift.fraction(thrusts_n, state.quaternion)
    memory = contact_step(memory, state.time_s, fraction, state.position_ned_m[2],
                          state.velocity_ned_mps, state.body_rates_radps, height_sigma_m)
    if memory.stage != LANDED:
        return memory, False
    hold = route.hold_s[target_index]
    return memory, not hold > 0.0 or state.time_s - memory.since_s >= hold


def touchdown_info(memory: ContactMemory, route: Route, info: Any, state: VehicleState,
                   thrusts_n: list[float], lift: Lift | None,
                   height_sigma_m: float = 0.0) -> tuple[ContactMemory, Any, list[float]]:
    """(memory, info, thrusts) after a controller's step: the thrusts to command
    (:func:`touchdown_thrusts`: idle once maybe landed on the descent), and ``info`` (its
    step info, a NamedTuple with ``target_index`` and ``done``) marked done when
    :func:`touchdown_step`, judging those thrusts, says it has arrived on the ground."""
    thrusts = touchdown_thrusts(memory, route, info.target_index, thrusts_n)
    memory, arrived = touchdown_step(memory, route, info.target_index, state, thrusts, lift, height_sigma_m)
    if arrived and not info.done:
        info = info._replace(done=True)
    return memory, info, thrusts
