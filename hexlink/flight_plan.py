"""The contract between the vehicle state machine and whatever runs the controller.

The vehicle (modes, arming, mission progress; :mod:`hexlink.vehicle`) decides *what* to fly
and says it as a :class:`FlightPlan` of :class:`Waypoint` values; the companion (or any
other runner) decides *how*, with the chosen controller, and reports back a
:class:`FlightProgress`. All three are values, so either side can be driven alone in tests.
The control laws read waypoints and nothing else of a mission: this module is the whole
vocabulary they share with the vehicle (docs/architecture.md, the import rules).

A plan is flown from wherever the vehicle is when its ``epoch`` starts: the runner builds a
new route (start = current position, then ``waypoints``) each time ``epoch`` changes, and
keeps flying the old one until then. One exception, :data:`PlanKind.OFFBOARD`: a new epoch
of that kind right after another one of that kind moves the target of the flight under
way (a setpoint streamed by a companion computer), and the runner keeps the controller's
memory, giving it the new target only (:func:`hexlink.controllers.retarget`), so that a
target that moves does not restart the reference from rest at every update.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from hexlink.state import VehicleState

if TYPE_CHECKING:  # the vehicle's side of the contract only; the control laws never see it
    from hexlink.mission.items import Mission

__all__ = ["IDLE_PLAN", "FlightPlan", "FlightProgress", "PlanKind", "VehicleProtocol", "Waypoint"]

_MAV_CMD_NAV_WAYPOINT = 16  # MAVLink's MAV_CMD_NAV_WAYPOINT (hexlink.mission.items names them all)


@dataclass(frozen=True)
class Waypoint:
    """A target the controllers fly to, in NED metres about home and radians.

    ``yaw_rad`` None keeps the heading the vehicle has; ``acceptance_radius_m`` None uses
    the controller's default; ``roll_rad``/``pitch_rad`` are only set by attitude items
    (seed 001); ``speed_mps`` None keeps the cruise speed in force. ``command`` and ``seq``
    say which mission item the waypoint flies (seq -1: one the vehicle made up, such as a
    hold point). ``landing`` is True for the touchdown point of a landing (a NAV_LAND, a
    return, a mission that ends on the ground): the vehicle reports LANDING while it is
    the target and the land detector may then disarm.
    """

    position_ned_m: tuple[float, float, float]
    yaw_rad: float | None = None
    hold_s: float = 0.0
    acceptance_radius_m: float | None = None
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    speed_mps: float | None = None
    command: int = _MAV_CMD_NAV_WAYPOINT
    seq: int = 0
    landing: bool = False


class PlanKind:
    """What a plan is for (strings, so they log and print as themselves)."""

    IDLE = "idle"  # disarmed or landed: motors off
    MISSION = "mission"  # the mission's waypoints from the current item on
    HOLD = "hold"  # stay where the vehicle is (AUTO.LOITER, pause)
    TAKEOFF = "takeoff"
    RETURN = "return"  # back above home, then down
    LAND = "land"  # straight down to the ground
    OFFBOARD = "offboard"  # one waypoint that setpoints, sticks or a followed target move: retargeted, not rebuilt


@dataclass(frozen=True)
class FlightPlan:
    """What to fly.

    Attributes
    ----------
    epoch : int
        Changes (increases) whenever anything else here changes.
    kind : str
        One of :class:`PlanKind`.
    armed : bool
        False: the runner sends zero thrust whatever ``waypoints`` say.
    waypoints : tuple of Waypoint
        NED metres about home; each ``Waypoint.seq`` is the mission item it came from
        (-1 for waypoints the vehicle made up, such as a hold point).
    """

    epoch: int
    kind: str
    armed: bool
    waypoints: tuple[Waypoint, ...] = ()


@dataclass(frozen=True)
class FlightProgress:
    """How far the runner got with plan ``epoch``.

    ``reached`` counts the plan's waypoints reached so far (in order); ``done`` is True once
    the last one is reached (and held, if it has a hold time).
    """

    epoch: int
    reached: int
    done: bool


IDLE_PLAN = FlightPlan(epoch=0, kind=PlanKind.IDLE, armed=False)


class VehicleProtocol(Protocol):
    """What the companion needs of a vehicle state machine (sans-IO: time is passed in).

    ``handle`` and ``tick`` return MAVLink messages (pymavlink objects) for the ground
    stations; the companion sends them on the GCS link. ``now_s`` is the companion clock
    (sim time); ``gcs_s`` the ground-station clock (wall time) that link loss, stream rates
    and protocol retries run on (``now_s`` if None: one clock, as in-process). ``observe`` is called after every
    control step with the plant state (None while the plant is silent: the state is not
    valid), the thrusts commanded and the progress of the plan being flown.
    """

    @property
    def plan(self) -> FlightPlan: ...

    def handle(self, msg, now_s: float, *, gcs_s: float | None = None) -> list: ...

    def tick(self, now_s: float, *, gcs_s: float | None = None) -> list: ...

    def observe(
        self,
        state: VehicleState | None,
        thrusts_n: Sequence[float],
        progress: FlightProgress | None,
        now_s: float,
        *,
        gcs_s: float | None = None,
    ) -> list: ...

    # Used by ``hexlink sitl MISSION`` to fly a file without a ground station.
    def load_mission(self, mission: Mission) -> None: ...

    def arm(self, now_s: float) -> str | None:
        """Arm; None on success, else the reason it was refused (one sentence)."""

    def start_mission(self, now_s: float) -> str | None:
        """Switch to AUTO.MISSION from the first item; None or the refusal reason."""
