"""Fault-tolerant control: what the controllers do once a rotor failure is known (issue 12, item 3).

Both airframes' controllers carry a :class:`FaultSupervision` in their memory. Every control
period it runs the detector (:mod:`hexlink.control.fault_detection`) on the state and the
thrusts just commanded, unless a failure is known already; a failure reported by the ground
station (MAV_CMD_INJECT_FAILURE, passed on by the companion: :func:`report`) is known at
once. The first failure known fixes the :class:`FaultResponse`, which lasts for the flight
(a controller rebuilt for a new plan takes it over: :func:`carry`):

* planar (seed 000): Du, Quan and Cai's controllability test (:func:`hexlink.control.
  controllability.degraded_mode`) on the believed effectiveness. ``full`` (the PPNNPN layout
  losing rotor 1, 2, 3 or 4): thrust, roll, pitch and heading all remain, so the mission goes
  on, over the five rotors (:class:`hexlink.control.fault_allocation.FaultAllocator`).
  ``yaw_free`` (every single failure of the seed's PNPNPN layout): the heading is given up
  (their degraded control), attitude, height and position are kept, and the vehicle lands
  where it is. ``spinning`` (PPNNPN's rotors 5 and 6): not even a still heading is left,
  the airframe spins up, and pitch and roll are held whatever the heading
  (:mod:`hexlink.control.spinning`) while it lands. ``uncontrollable``: it lands all the
  same (the best there is).
* omni (seed 001): five of six fixed rotors keep every torque and the force in the intact
  pairs' plane (:mod:`hexlink.control.omni_fault`), so the attitude is freed to put the
  needed force in that plane; the mission's attitudes can no longer be held, so it lands.

The vehicle is told through the step's info (``fault_response``, ``fault_new``): it says
so (STATUSTEXT, HEARTBEAT system status) and switches to LAND where the response lands;
the in-process runner does the same switch (sim.closed_loop), so both fly the same flight.

Pure: no clocks, no I/O; the same code runs in-process, in the companion and in replay.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Final, NamedTuple, final

from hexlink.airframe import OmniHexParams, PlanarHexParams
from hexlink.control.controllability import degraded_mode
from hexlink.control.fault_detection import FaultDetector
from hexlink.control.fault_memory import SOURCE_REPORTED, FaultMemory, RotorFault
from hexlink.control.route import GROUND_START_HEIGHT_M
from hexlink.state import VehicleState

__all__ = [
    "ACTION_CONTINUE",
    "ACTION_LAND",
    "IN_AIR_HEIGHT_M",
    "LANDING_HEIGHT_M",
    "MODE_SPINNING",
    "FaultResponse",
    "FaultSupervision",
    "believed_effectiveness",
    "carry",
    "decision_effectiveness",
    "initial_supervision",
    "report",
    "respond",
    "supervise",
]

MODE_SPINNING = "spinning"
"""The heading cannot be held even still: with zero roll and pitch moments the rotors left
cannot balance the yaw reaction torque at hover thrust (the full system's ACAI is negative,
PPNNPN losing rotor 5 or 6), so the airframe spins up; pitch and roll are then held by
:mod:`hexlink.control.spinning`, which keeps the thrust direction whatever the heading."""
ACTION_CONTINUE = "continue"
ACTION_LAND = "land"
FULL_AUTHORITY_FRACTION = 0.25
"""The mission goes on only if the full system's control authority (ACAI) after the failure
is at least this fraction of the healthy airframe's: a rotor left with a few per cent
keeps the ACAI just above zero, which is controllability on paper, not in a gust."""
DEAD_BELOW = 0.25
"""A rotor reported to keep less than this of its thrust is flown as stopped: a rotor that
gives little must not be what the allocation counts on."""
SPIN_ACAI = 1e-6
"""A full-system ACAI below minus this (N, mixed units as the ACAI's) puts the hover wrench
outside the attainable set: :data:`MODE_SPINNING`. The seed's PNPNPN layout after one stop
sits on the boundary (0 to round-off) and stays ``yaw_free``."""
IN_AIR_HEIGHT_M = 0.3
"""Above home by more than this (m), the detector compares: below it the ground may carry
part of the weight, a wrench the model does not know (the land detector's own margin)."""
LANDING_HEIGHT_M = 1.0
"""On the way down to a waypoint on the ground, the detector compares only above this (m):
flown on an estimate, the height can be a few decimetres high (the barometer's drift), so a
vehicle already standing on the ground may believe itself above :data:`IN_AIR_HEIGHT_M`,
and the ground's reaction reads as a lost rotor (the omni on paper test 4, on its filter,
sensor seed 0: rotor 4 "failed" 1.5 s after touchdown, the estimate 0.4 m up)."""


class FaultResponse(NamedTuple):
    """What the controller does about a known rotor failure.

    Fields
    ------
    fault : the failure (rotor 1..6, believed effectiveness, when, detected or reported)
    mode : ``full``, ``yaw_free``, ``spinning``, ``uncontrollable`` (planar) or
        ``five_rotors`` (omni)
    action : :data:`ACTION_CONTINUE` (fly the mission on) or :data:`ACTION_LAND`
    hover_thrust_margin : planar: the thrust left above the weight with the moments the
        mode keeps at zero, as a fraction of the weight; omni: that of one intact pair
    """

    fault: RotorFault
    mode: str
    action: str
    hover_thrust_margin: float

    def effectiveness_at(self, time_s: float, motor_time_constant_s: float) -> tuple[float, float, float, float, float, float]:
        """The six rotors' effectiveness the allocation counts on at ``time_s`` (1 but for the
        failed one). A reported failure: as reported. A detected one: the detector's estimate
        when it latched (a stopped rotor is seen spinning down, at about half its thrust),
        then decaying to nothing through the rotor lag the model believes, as a stopped
        rotor's thrust does (``f`` follows ``w^2``, so at half the lag's time constant).

        Except with the heading given up (``yaw_free``): there the belief stays at the
        estimate. Counted as stopped, a seed-layout (PNPNPN) rotor puts the hover on the
        boundary of the attainable set (Du, Quan and Cai), where the heading has no
        authority left in one sense; measured, a yaw rate caught in the transient then grows
        until the Euler-angle locomotion loop loses the attitude 3-4 s later, while the kept
        belief holds the allocation inside the set and the feedback absorbs the thrust it does
        not get (docs/airframes.md#fault-tolerant-control). Spinning (:data:`MODE_SPINNING`),
        the belief decays: the hover is outside the set anyway, and a stopped rotor counted
        at half would put an unanswered pitch or roll moment of several N m on the spin law."""
        e = [1.0] * 6
        believed = believed_effectiveness(self.fault)
        if self.fault.source != SOURCE_REPORTED and self.mode != "yaw_free":
            elapsed = max(0.0, time_s - self.fault.time_s)
            believed = believed * math.exp(-2.0 * elapsed / motor_time_constant_s) if motor_time_constant_s > 0.0 else 0.0
            believed = 0.0 if believed < 1e-3 else believed
        e[self.fault.rotor - 1] = believed
        return e[0], e[1], e[2], e[3], e[4], e[5]


def believed_effectiveness(fault: RotorFault) -> float:
    """What the allocation counts on the failed rotor to give: the fraction detected or
    reported, 0 below :data:`DEAD_BELOW` (a rotor that gives little must not be counted on).

    A detected stop is first seen with the rotor spinning down through its lag, at about half
    its thrust; :meth:`FaultResponse.effectiveness_at` lets that belief decay as the rotor does."""
    believed = fault.effectiveness
    return 0.0 if not believed >= DEAD_BELOW else min(1.0, believed)


def decision_effectiveness(fault: RotorFault) -> float:
    """What the response (fly on or land) is decided on: a detected failure as a stopped
    rotor (the worst its estimate allows), a reported one as reported."""
    return believed_effectiveness(fault) if fault.source == SOURCE_REPORTED else 0.0


@final
class FaultSupervision:
    """The fault-tolerant part of a controller's memory: a value, made every control period
    and never written after (a final class rather than a NamedTuple for the compiled build's
    sake, as :class:`~hexlink.control.fault_memory.FaultMemory`); equal ones compare equal,
    and it pickles and copies.

    Attributes
    ----------
    detector : the detector's memory (None: no detector runs)
    response : the response in force (None: no failure known)
    new : a reported response not yet announced in a step's info (:func:`supervise`)
    """

    __slots__ = ("detector", "new", "response")

    def __init__(self, detector: FaultMemory | None, response: FaultResponse | None, new: bool) -> None:
        self.detector: Final = detector
        self.response: Final = response
        self.new: Final = new

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, FaultSupervision) and self.new == other.new and self.response == other.response
                and self.detector == other.detector)

    def __hash__(self) -> int:
        return hash((self.detector, self.response, self.new))

    def __repr__(self) -> str:
        return f"FaultSupervision({self.detector!r}, {self.response!r}, {self.new!r})"

    def __reduce__(self) -> tuple[type, tuple[FaultMemory | None, FaultResponse | None, bool]]:
        return FaultSupervision, (self.detector, self.response, self.new)


def initial_supervision(detector: FaultDetector | None, known: FaultResponse | None = None) -> FaultSupervision:
    """Supervision at the start of a plan: a fresh detector, or the response already known."""
    memory = detector.initial_memory() if detector is not None and known is None else None
    return FaultSupervision(memory, known, False)


def respond(model: PlanarHexParams | OmniHexParams, fault: RotorFault) -> FaultResponse:
    """The response to ``fault`` (module docstring): continue only where full control is left."""
    if isinstance(model, OmniHexParams):
        # One intact pair carries the weight (omni_fault's derivation): its margin.
        pair_n = 2.0 * model.thrust_max_n
        margin = pair_n / (model.mass_kg * model.gravity_mps2) - 1.0
        return FaultResponse(fault, "five_rotors", ACTION_LAND, margin)
    e = [1.0] * 6
    e[fault.rotor - 1] = decision_effectiveness(fault)
    degraded = degraded_mode(model, e)
    healthy = degraded_mode(model, [1.0] * 6)
    enough = degraded.acai_full >= FULL_AUTHORITY_FRACTION * healthy.acai_full
    mode = degraded.mode if degraded.mode != "full" or enough else "yaw_free"
    if mode == "yaw_free" and degraded.acai_full < -SPIN_ACAI:
        mode = MODE_SPINNING
    action = ACTION_CONTINUE if mode == "full" and degraded.hover_thrust_margin > 0.0 else ACTION_LAND
    return FaultResponse(fault, mode, action, float(degraded.hover_thrust_margin))


def supervise(
    model: PlanarHexParams | OmniHexParams,
    detector: FaultDetector | None,
    supervision: FaultSupervision,
    state: VehicleState,
    thrusts_n: Sequence[float],
    target_down_m: float = -math.inf,
) -> tuple[FaultSupervision, bool]:
    """One control period: ``thrusts_n`` (N) were just commanded on ``state``, flying to a
    target at NED down ``target_down_m`` (m; a target on the ground raises the height the
    detector needs to :data:`LANDING_HEIGHT_M`).

    Runs the detector while no failure is known; a failure found decides the response,
    which the next step flies. Returns the new supervision and whether this step's info
    announces a response (found now, or reported since the last step)."""
    if supervision.response is not None:
        if supervision.new:
            return FaultSupervision(supervision.detector, supervision.response, False), True
        return supervision, False
    if detector is None or supervision.detector is None:
        return supervision, False
    landing = target_down_m >= -GROUND_START_HEIGHT_M  # a target on the ground (route.py's rule)
    in_air = -state.position_ned_m[2] > (LANDING_HEIGHT_M if landing else IN_AIR_HEIGHT_M)
    memory, fault = detector.step(state, thrusts_n, supervision.detector, in_air)
    if fault is None:
        return FaultSupervision(memory, None, False), False
    return FaultSupervision(memory, respond(model, fault), False), True


def report(
    model: PlanarHexParams | OmniHexParams,
    supervision: FaultSupervision,
    rotor: int,
    effectiveness: float,
    time_s: float,
) -> FaultSupervision:
    """A failure the companion was told of (injected): known from now on.

    A restored rotor (effectiveness 1) or a second failure while one is known changes
    nothing: the response of the first failure stays for the flight (one failure is what
    the allocation and the detector handle; docs/airframes.md)."""
    if supervision.response is not None or not (0.0 <= effectiveness < 1.0) or math.isnan(effectiveness):
        return supervision
    fault = RotorFault(int(rotor), float(effectiveness), float(time_s), SOURCE_REPORTED)
    return FaultSupervision(supervision.detector, respond(model, fault), True)


def carry(supervision: FaultSupervision | None) -> FaultResponse | None:
    """What a controller rebuilt for a new plan takes over from the old one's memory."""
    return None if supervision is None else supervision.response
