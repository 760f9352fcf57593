"""What a run with a rotor failure measured: the figures of issue 12's rotor-failure matrix.

:class:`FailureWatch` follows an in-process run (``sim.closed_loop._fly``) from the plant's
side: when a failure took effect (the plant model's ``failures``), where the vehicle was,
when the controller knew of it and what it decided (the step info's ``fault_response``),
the largest tilt from then on, and the touchdown: the vertical speed of the last state
before the ground, and how far from the failure point it came down.

Outcomes (:attr:`FailureFigures.outcome`): ``completed`` (the mission flown to its end on
the rotors left), ``landed`` (a failsafe landing at no more than :data:`SAFE_TOUCHDOWN_MPS`),
``crashed`` (harder than that, or the run diverged: the attitude lost), or ``airborne``
(the run ended another way: a time limit). A touchdown at 1 m/s or less counts as safe
(issue 12).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from hexlink.state import VehicleState

__all__ = ["SAFE_TOUCHDOWN_MPS", "FailureFigures", "FailureWatch", "on_ground", "tilt_rad", "touches_down"]

SAFE_TOUCHDOWN_MPS = 1.0
_GROUND_M = 1e-3  # down within a millimetre of the ground (d = 0): touching it


def touches_down(previous_down_m: float, down_m: float) -> bool:
    """Whether a vehicle that was above the ground at ``previous_down_m`` (NED down, m) is on
    it at ``down_m``: the touchdown every failsafe landing ends at."""
    return previous_down_m < -_GROUND_M <= down_m


def on_ground(down_m: float) -> bool:
    """Whether a vehicle at ``down_m`` (NED down, m) is on the ground: a failsafe landing
    that begins there (a false alarm while it stands at the start) has landed already."""
    return down_m >= -_GROUND_M


def tilt_rad(state: VehicleState) -> float:
    """Angle between the body z axis and the NED down axis, rad (0 level, pi upside down)."""
    _, x, y, _ = state.quaternion
    cos_tilt = 1.0 - 2.0 * (x * x + y * y)  # R[2][2] of the body-to-NED rotation
    return math.acos(max(-1.0, min(1.0, cos_tilt)))


@dataclass(frozen=True)
class FailureFigures:
    """The figures of one run with a rotor failure (SI units; None where not reached)."""

    rotor: int
    effectiveness: float
    failure_time_s: float
    detected: bool
    detection_source: str | None
    detection_delay_s: float | None
    mode: str | None
    action: str | None
    max_tilt_deg: float
    touchdown_speed_mps: float | None
    failure_to_touchdown_m: float | None
    outcome: str

    def as_dict(self) -> dict:
        out = asdict(self)
        for key, value in out.items():
            if isinstance(value, float):
                out[key] = round(value, 4)
        return out


class FailureWatch:
    """Feed it every state before the controller's step (:meth:`on_state`) and every step's
    info (:meth:`on_info`); :meth:`figures` at the end."""

    def __init__(self) -> None:
        self.failure: tuple[int, float, float] | None = None  # rotor, effectiveness, time
        self.failure_position: tuple[float, float, float] | None = None
        self.response = None
        self.max_tilt_rad = 0.0
        self.touchdown_speed_mps: float | None = None
        self.touchdown_position: tuple[float, float, float] | None = None
        self._previous: VehicleState | None = None

    def on_failures(self, failures) -> None:
        """The plant's failures that took effect so far (the first one is the one measured)."""
        if self.failure is None and failures:
            first = failures[0]
            self.failure = (first.rotor, first.effectiveness, first.time_s)

    def on_state(self, state: VehicleState) -> bool:
        """A state; True once it touches the ground after a failure (the touchdown)."""
        previous, self._previous = self._previous, state
        if self.failure is None:
            return False
        if self.failure_position is None:
            self.failure_position = state.position_ned_m
        self.max_tilt_rad = max(self.max_tilt_rad, tilt_rad(state))
        if (self.touchdown_speed_mps is None and previous is not None
                and touches_down(previous.position_ned_m[2], state.position_ned_m[2])):
            # The plant clamps the velocity at contact: the state before it says how fast.
            self.touchdown_speed_mps = max(0.0, previous.velocity_ned_mps[2])
            self.touchdown_position = state.position_ned_m
            return True
        return False

    def on_info(self, info) -> None:
        if self.response is None and getattr(info, "fault_response", None) is not None:
            self.response = info.fault_response

    def figures(self, completed: bool, diverged: bool) -> FailureFigures | None:
        """The run's figures (None without a failure)."""
        if self.failure is None:
            return None
        rotor, effectiveness, failure_t = self.failure
        response = self.response
        delay = None if response is None else response.fault.time_s - failure_t
        distance = None
        if self.touchdown_position is not None and self.failure_position is not None:
            dn = self.touchdown_position[0] - self.failure_position[0]
            de = self.touchdown_position[1] - self.failure_position[1]
            distance = math.hypot(dn, de)
        speed = self.touchdown_speed_mps
        if diverged or (speed is not None and speed > SAFE_TOUCHDOWN_MPS):
            outcome = "crashed"
        elif completed:
            outcome = "completed"
        elif speed is not None:
            outcome = "landed"
        else:
            outcome = "airborne"
        return FailureFigures(
            rotor, effectiveness, failure_t, response is not None,
            None if response is None else response.fault.source, delay,
            None if response is None else response.mode, None if response is None else response.action,
            math.degrees(self.max_tilt_rad), speed, distance, outcome)
