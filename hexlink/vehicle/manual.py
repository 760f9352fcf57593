"""POSCTL and ALTCTL from MANUAL_CONTROL: the stick stream, the switch rule, the loss
failsafe, and the carrot the sticks move, wired to the other parts (sans-IO).

:class:`ManualControl` takes MANUAL_CONTROL (a ground station's joystick, or MAVSDK's
``ManualControl.set_manual_control_input``), shapes the sticks and moves the target of
:mod:`hexlink.vehicle.sticks` after every control step while POSCTL or ALTCTL is in force,
in a plan of kind OFFBOARD that the runner retargets (its controller keeps its memory)
whenever the target moved :data:`~hexlink.vehicle.offboard.MOVE_M` or turned
:data:`~hexlink.vehicle.offboard.TURN_RAD`, as OFFBOARD's carrot does.

Rules
-----
- A MANUAL_CONTROL addressed to us (``target`` 0 or our system id) is the stream; every
  axis value is usable (out of range: clamped; INT16_MAX: centred), so every one counts.
- The switch to POSCTL or ALTCTL (DO_SET_MODE main 3 or 2, SET_MODE, DO_SET_STANDARD_MODE
  POSITION_HOLD / ALTITUDE_HOLD) is DENIED, with a STATUSTEXT, unless the last
  MANUAL_CONTROL is at most ``COM_RC_LOSS_T`` old (at least :data:`MIN_WINDOW_S`): PX4's
  "no manual control input" refusal. It is allowed disarmed and on the ground, as PX4's.
- Loss: in POSCTL or ALTCTL, ``COM_RC_LOSS_T`` (PX4's 0.5 s) without MANUAL_CONTROL is
  PX4's RC-loss failsafe: one CRITICAL STATUSTEXT and ``NAV_RCL_ACT``'s action, PX4's
  numbering and default (2, return; 1 hold, 3 land, 5 terminate and 6 disarm cut the
  motors; 4, which PX4 does not define, returns), through
  :func:`hexlink.vehicle.loss_action.take_loss_action`. Only these modes: the sticks
  fly nothing in the others (PX4's COM_RCL_EXCEPT would also take the auto modes; a
  ground-station joystick that stops after a switch back to a hold must not force a
  return). Meanwhile the sticks of a stale stream count as centred.
- On the ground (the land detector) with the throttle not above its dead zone, the plan
  is idle (motors off, armed): the vehicle takes off when the throttle climbs, and a
  descent that touches down ends idle, so ``COM_DISARM_LAND`` disarms it as after any
  landing.
- Timing: the stream's age, the switch window and COM_RC_LOSS_T are on the ground-station
  clock (wall time in the pair: README, "Time"), as a joystick is timed by a person; the
  carrot moves on sim time, with the flight.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial
from typing import Any

from hexlink.flight_plan import PlanKind, Waypoint
from hexlink.geometry import quat_to_euler
from hexlink.params import Params
from hexlink.vehicle.commander import Commander
from hexlink.vehicle.land_detector import LandDetector
from hexlink.vehicle.loss_action import take_loss_action
from hexlink.vehicle.modes import MANUAL_MODES, Mode
from hexlink.vehicle.navigator import Navigator
from hexlink.vehicle.offboard import Offboard
from hexlink.vehicle.outbox import Outbox
from hexlink.vehicle.state_watch import StateWatch
from hexlink.vehicle.sticks import (
    OMNI_LAG_S,
    ManualCarrot,
    Sticks,
    StickSettings,
    altitude_command,
    position_command,
    sticks_of,
)

__all__ = ["CENTRED", "MANUAL_MESSAGES", "MIN_WINDOW_S", "ManualControl", "rc_loss_action"]

MANUAL_MESSAGES = frozenset({"MANUAL_CONTROL"})
"""The messages :meth:`ManualControl.on_message` takes."""
MIN_WINDOW_S = 0.1
"""The switch needs a MANUAL_CONTROL at most max(COM_RC_LOSS_T, this) old (s)."""
CENTRED = Sticks(0.0, 0.0, 0.0, 0.0)

# NAV_RCL_ACT 1..6 (PX4's commander_params.c): 1 hold, 2 return, 3 land, 5 terminate, 6 disarm.
_RCL_ACTIONS = {1: "hold", 2: "return", 3: "land", 4: "return", 5: "disarm", 6: "disarm"}
_NAMES = {Mode.POSCTL: "POSCTL", Mode.ALTCTL: "ALTCTL"}


def rc_loss_action(code: float) -> str:
    """What NAV_RCL_ACT does on manual control loss: ``"hold"``, ``"return"``, ``"land"`` or
    ``"disarm"`` (module docstring); a value that is not one of its codes returns."""
    whole = int(code) if math.isfinite(code) else 2
    return _RCL_ACTIONS.get(whole, "return")


class ManualControl:
    """The stick stream, POSCTL and ALTCTL (module docstring).

    Parameters
    ----------
    system_id : int
        Ours: MANUAL_CONTROL for another vehicle is left to it.
    params, commander, navigator, watch, land, outbox
        The vehicle's parts this one reads and drives.
    clocks : (callable, callable)
        Sim time and the ground-station clock of the call the vehicle is in (s).
    omni : bool
        The omni-hex's loops fly it (where they stop: :class:`~hexlink.vehicle.sticks.ManualCarrot`).
    """

    def __init__(self, system_id: int, params: Params, commander: Commander, navigator: Navigator,
                 watch: StateWatch, land: LandDetector, outbox: Outbox,
                 clocks: tuple[Callable[[], float], Callable[[], float]], *, omni: bool = False) -> None:
        self._system_id = system_id
        self._params = params
        self._commander = commander
        self._navigator = navigator
        self._watch = watch
        self._land = land
        self._outbox = outbox
        self._now, self._gcs_now = clocks
        self.sticks = CENTRED
        """The last sticks taken, unshaped."""
        self.last_input_s: float | None = None
        """Ground-station time of the last MANUAL_CONTROL taken; None before the first."""
        self.taken = 0
        self._carrot = ManualCarrot(OMNI_LAG_S if omni else None)
        self._flying: str | None = None  # the manual mode the carrot last flew
        self._lost_reported = False
        self._settings_version = -1
        self._settings = StickSettings()
        for mode in MANUAL_MODES:
            commander.mode_problems[mode] = partial(self.switch_problem, mode)
            navigator.carrots[mode] = self._target

    # -- the stream ----------------------------------------------------------------------

    def on_message(self, msg: Any, gcs_s: float) -> bool:
        """One MANUAL_CONTROL at ground-station time ``gcs_s``; True if it was taken."""
        if getattr(msg, "target", 0) not in (0, self._system_id):
            return False
        self.sticks = sticks_of(msg.x, msg.y, msg.z, msg.r)
        self.last_input_s = gcs_s
        self.taken += 1
        self._lost_reported = False
        return True

    def age_s(self, gcs_s: float) -> float:
        """Seconds since the last MANUAL_CONTROL (inf before the first)."""
        if self.last_input_s is None:
            return math.inf
        return max(0.0, gcs_s - self.last_input_s)

    def switch_problem(self, mode: str) -> str | None:
        """Why a switch to ``mode`` (POSCTL or ALTCTL) is refused now (a sentence), or None."""
        age = self.age_s(self._gcs_now())
        if age <= max(self._params.get("COM_RC_LOSS_T"), MIN_WINDOW_S):
            return None
        name = _NAMES[mode]
        if math.isinf(age):
            return f"{name} refused: no manual control input; send MANUAL_CONTROL (10 Hz or more) first"
        return f"{name} refused: no manual control input for {age:.1f} s; send MANUAL_CONTROL at 10 Hz or more"

    def tick(self, gcs_s: float) -> None:
        """The loss failsafe (in POSCTL and ALTCTL)."""
        if self._commander.mode not in MANUAL_MODES or self._lost_reported:
            return
        loss_s = self._params.get("COM_RC_LOSS_T")
        if self.age_s(gcs_s) <= loss_s:
            return
        self._lost_reported = True
        take_loss_action(self._commander, self._outbox, rc_loss_action(self._params.get("NAV_RCL_ACT")),
                         f"Manual control lost for {loss_s:g} s", "Manual control loss: disarmed")

    # -- what to fly ---------------------------------------------------------------------

    def follow(self, now_s: float) -> None:
        """Move the target after each state, in POSCTL or ALTCTL (armed): a new plan when it
        moved materially, idle while on the ground and not climbing."""
        commander = self._commander
        mode = commander.mode
        if mode not in MANUAL_MODES or not commander.armed:
            self._flying = None
            return
        plan = self._navigator.plan
        target = self._target()
        if target is None:
            if plan.kind == PlanKind.OFFBOARD and self._land.on_ground:
                self._navigator.fly_mode(mode, commander.armed)  # touched down: idle
            return
        if (plan.kind != PlanKind.OFFBOARD or len(plan.waypoints) != 1
                or Offboard.moved(target, plan.waypoints[0])):
            self._navigator.fly_offboard(commander.armed, target)

    def _target(self) -> Waypoint | None:
        """The carrot moved to now (None: idle on the ground, or no state)."""
        mode = self._commander.mode
        state = self._watch.state
        if state is None or mode not in MANUAL_MODES:
            return None
        if mode != self._flying:
            self._carrot.reset()  # a mode entered: from where the vehicle is
            self._flying = mode
        sticks = self.sticks if self.age_s(self._gcs_now()) <= self._params.get("COM_RC_LOSS_T") else CENTRED
        heading = quat_to_euler(state.quaternion)[2]
        settings = self._stick_settings()
        command = (position_command if mode == Mode.POSCTL else altitude_command)(sticks, heading, settings)
        if self._land.on_ground and command.down_mps >= 0.0:
            self._carrot.reset()  # idle until the throttle climbs; then from the ground
            return None
        return self._carrot.step(command, self._now(), state.position_ned_m, state.velocity_ned_mps, heading)

    def _stick_settings(self) -> StickSettings:
        params = self._params
        if params.version != self._settings_version:
            self._settings_version = params.version
            get = params.get
            self._settings = StickSettings(
                get("MPC_VEL_MANUAL"), get("MPC_Z_VEL_MAX_UP"), get("MPC_Z_VEL_MAX_DN"),
                math.radians(get("MPC_MAN_Y_MAX")), math.radians(get("MPC_MAN_TILT_MAX")),
                get("MPC_HOLD_DZ"), get("MPC_XY_MAN_EXPO"), get("MPC_Z_MAN_EXPO"), get("MPC_YAW_EXPO"))
        return self._settings
