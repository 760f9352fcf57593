"""The vehicle: modes, arming, mission progress and failsafes, as a sans-IO state machine.

:class:`Vehicle` implements :class:`~hexlink.flight_plan.VehicleProtocol`. It takes the
ground stations' messages (``handle``), the time (``tick``) and what the controller did
(``observe``), returns the MAVLink messages to send, and says what to fly as a
:class:`~hexlink.flight_plan.FlightPlan` (``plan``). It never touches a socket or a clock.

How the package is split (as PX4 splits its commander, navigator and land detector)
-----------------------------------------------------------------------------------
- :mod:`~hexlink.vehicle.facade`: :class:`Vehicle`, which routes each input to the part
  that owns it and drains what they said.
- :mod:`~hexlink.vehicle.commander`: arming, disarming and mode changes; its
  ``change_mode`` is the one place the mode is written.
- :mod:`~hexlink.vehicle.navigator`: the plan for the mode in force and the mission flown
  (items reached, current item, home).
- :mod:`~hexlink.vehicle.mission_progress`: the mission state, one enum and one table of
  transitions.
- :mod:`~hexlink.vehicle.commands`: COMMAND_LONG/COMMAND_INT/SET_MODE, retries and ACKs;
  :mod:`~hexlink.vehicle.failure_injection`: MAV_CMD_INJECT_FAILURE's answer.
- :mod:`~hexlink.vehicle.land_detector`, :mod:`~hexlink.vehicle.link_loss`,
  :mod:`~hexlink.vehicle.state_watch`: on-ground and auto-disarm, the GCS link failsafe,
  the state's validity. :mod:`~hexlink.vehicle.navigation_health`: what the navigation
  filter's reports mean for telemetry, arming and the land failsafe (estimate mode).
- :mod:`~hexlink.vehicle.guided`: OFFBOARD wired to the other parts and the guided
  commands (DO_REPOSITION, DO_CHANGE_SPEED, DO_ORBIT); :mod:`~hexlink.vehicle.offboard`
  the setpoint stream, switch rule, loss failsafe and targets reported;
  :mod:`~hexlink.vehicle.setpoints` the setpoint messages decoded and the carrot they move.
- :mod:`~hexlink.vehicle.manual`: POSCTL and ALTCTL from MANUAL_CONTROL (the switch rule,
  the RC-loss failsafe), on :mod:`~hexlink.vehicle.sticks` (PX4's stick shaping and the
  carrot the sticks move); :mod:`~hexlink.vehicle.follow_me`: AUTO.FOLLOW_TARGET from
  FOLLOW_TARGET, on :mod:`~hexlink.vehicle.follow_target` (the target's track and where to
  fly); :mod:`~hexlink.vehicle.loss_action`: the failsafe of a lost stream (setpoints,
  sticks).
- :mod:`~hexlink.vehicle.battery_guard`: the battery failsafe
  (:mod:`~hexlink.vehicle.battery_monitor`) wired to the parameters and the commander;
  :mod:`~hexlink.vehicle.maintenance`: the log protocol (:mod:`~hexlink.vehicle.log_transfer`)
  and PREFLIGHT_CALIBRATION (:mod:`~hexlink.vehicle.calibration`) wired to the other parts.
- :mod:`~hexlink.vehicle.reporter` and :mod:`~hexlink.vehicle.outbox`: telemetry streams
  and on-change messages; the queue every part writes to. :mod:`~hexlink.vehicle.modes`:
  the modes and their PX4 encoding.

How a runner (the companion) drives it
--------------------------------------
- Every message from the GCS link: ``replies = vehicle.handle(msg, now_s)``; send each
  reply to the peer the message came from (replies carry their target ids) or to all.
- About 50 Hz or faster (at least twice the fastest stream, 10 Hz): ``vehicle.tick(now_s)``
  returns telemetry and protocol retries; send them to every peer.
- After every control step: ``vehicle.observe(state, thrusts_n, progress, now_s)`` with the
  plant state (None while the plant is silent), the six thrusts commanded (N) and the
  :class:`~hexlink.flight_plan.FlightProgress` of the plan being flown (None before the
  first step of a plan); send what it returns to every peer. Flying on the navigation
  filter's estimate (``--state estimate``), follow it with
  ``vehicle.on_navigation(report, now_s)`` (the stage's
  :class:`~hexlink.estimation.stage.NavigationReport`) and send what that returns too;
  in truth mode never call it.
- Whenever ``vehicle.plan.epoch`` changes: build a new route from the current position
  through ``plan.waypoints`` and report progress against the new epoch. Kind ``IDLE``
  means zero thrust whatever ``plan.armed`` says (armed and idle is "armed on the ground,
  waiting"); ``plan.armed`` False means zero thrust whatever the kind.
- Whenever ``vehicle.params.version`` changes: rebuild the controller with
  ``params.locomotion_gains()``, ``params.lelkov_gains()`` and ``params.path_gains()``,
  keeping its route and memory (gains take effect in flight). Acceptance radius, takeoff
  and return altitudes and the landing speed go into the waypoints and apply from the next
  plan; a plan is never rebuilt for a parameter change, because a new route starts its
  reference from rest and would brake the vehicle.
- The runner's own commands (``arm``, ``start_mission``, ``load_mission``...) answer at once;
  what they say goes out with the next ``handle``, ``tick`` or ``observe``.
- After ``handle``: ``vehicle.pop_events()`` returns what the runner must act on, today the
  :class:`~hexlink.vehicle.failure_injection.FailureInjected` of accepted failure
  injections (one per rotor), which the companion passes to the plant and the controller.

Decisions the specification left open (docs/mavlink.md)
---------------------------------------------------------------
- Modes are PX4's AUTO sub modes (FOLLOW_TARGET among them), OFFBOARD, POSCTL and ALTCTL;
  the vehicle boots in AUTO.LOITER ("Hold"), which on the ground means "armed, motors idle,
  waiting". Other main modes are DENIED.
- OFFBOARD (docs/mavlink.md#offboard-and-guided-control): the switch needs a setpoint
  younger than COM_OF_LOSS_T and 0.5 s (a 2 Hz stream); COM_OF_LOSS_T of silence in
  OFFBOARD is the loss failsafe, COM_OBL_RC_ACT (PX4's default without RC: return).
  Setpoints are flown as a carrot in a one-waypoint OFFBOARD plan whose epoch changes when
  the carrot moved 5 cm; the runner retargets its controller then, keeping its memory.
  DO_REPOSITION and DO_ORBIT (a polygon) fly in AUTO.LOITER and hold; DO_CHANGE_SPEED in
  flight re-flies them, or the mission's horizontal legs, at the new speed.
- POSCTL / ALTCTL (docs/mavlink.md#manual-control-posctl-and-altctl): the switch needs a
  MANUAL_CONTROL younger than COM_RC_LOSS_T; its silence for COM_RC_LOSS_T in those modes is
  PX4's RC-loss failsafe, NAV_RCL_ACT (default: return). AUTO.FOLLOW_TARGET
  (docs/mavlink.md#follow-me) needs no target to enter and holds without one. All three fly
  a carrot in a plan of kind OFFBOARD, retargeted as OFFBOARD's is.
- DO_SET_HOME (mission item or command) and SET_HOME_POSITION move the home returns go to,
  not the local origin; HOME_POSITION reports it. A GF_ACTION 3 breach returns to the
  fence's return point when it has one.
- Arming: refused (TEMPORARILY_REJECTED) without a valid state, and (DENIED) in
  AUTO.MISSION without a flyable mission. Arming in AUTO.MISSION flies the mission at
  once (PX4 does the same); in AUTO.LOITER it waits on the ground. Disarming in the air
  is DENIED. ``param2 = 21196`` forces either. Result codes: TEMPORARILY_REJECTED when
  waiting can fix it (no state yet), DENIED when the operator must act.
- Takeoff, land and return need the vehicle armed. NAV_TAKEOFF's param 7 is AMSL in
  COMMAND_LONG (PX4, MAVLink); NaN or 0 take ``MIS_TAKEOFF_ALT``; an altitude below home
  plus 0.5 m is refused with a sentence saying that param 7 is AMSL. NAV_LAND lands where
  the vehicle is (its latitude/longitude are not used).
- Start: DO_SET_MODE AUTO.MISSION resumes at the current item (MAVSDK's pause/resume),
  or restarts from item 0 after a completed mission; MISSION_START starts at ``param1``
  (its ``param2``, the last item, is not supported and ignored); ``start_mission()``
  starts at item 0. Leaving AUTO.MISSION, or disarming, pauses an active mission.
- Mission progress: MISSION_ITEM_REACHED for every item in order, DO_ items included
  when the vehicle passes them (right after the navigation item before them, or at the
  start); MISSION_CURRENT on every change and at 1 Hz. After the last item the mission is
  COMPLETE and the vehicle holds at the last waypoint in AUTO.LOITER, or, when the mission
  ends on the ground (last item NAV_LAND or NAV_RETURN_TO_LAUNCH, or a waypoint at ground
  level), lands there, stays in AUTO.MISSION and disarms once landed. A new current item
  (DO_SET_MISSION_CURRENT, MISSION_SET_CURRENT) on a completed mission that is not being
  flown makes it PAUSED there, so that AUTO.MISSION resumes from it.
- NAV_LAND items are flown as PX4 does: level to above the landing point, then straight
  down; return (mode and item) climbs to ``RTL_RETURN_ALT`` if lower, flies home level and
  comes straight down. Every final descent runs its last 2 m at ``MPC_LAND_SPEED``; the
  climbs and descents the vehicle plans keep PX4's ``MPC_Z_VEL_MAX_UP`` /
  ``MPC_Z_VEL_MAX_DN`` (:mod:`hexlink.navigation`, "Vertical speed limits").
- The atomic mission rule: a new mission replaces the old one only at the upload's final
  ACK. If the vehicle is flying a mission then, it switches to the new one at item 0 and
  says so in a STATUSTEXT (or holds, saying why, if the new one cannot be flown); in any
  other mode the new mission waits, NOT_STARTED. A clear while flying a mission holds.
- A committed mission that this airframe cannot fly (attitude waypoints on the planar
  hex) stays stored, is reported by STATUSTEXT, and is refused at start and arming.
- Feasibility (:func:`hexlink.mission.feasibility.check_mission`, after PX4's navigator):
  at an upload's final ACK, and in ``load_mission``, the whole mission is checked about
  the home in force with the parameters in force (``MIS_MIN_ALT``, ``MIS_MAX_ALT``,
  ``MIS_DIST_1WP``, ``MIS_DIST_WPS``); a refusal answers the check's MAV_MISSION_RESULT,
  says its sentence in a STATUSTEXT and keeps the mission in use.
- Landed state: on the ground when within 0.15 m of the ground plane (down = 0, the flat
  ground at home) and slower than 0.3 m/s, for 0.3 s (at once at start-up); TAKEOFF and
  LANDING while a takeoff or a final descent is being flown. Auto-disarm
  ``COM_DISARM_LAND`` s after a landing (only after the vehicle has flown, or while a
  landing is commanded); ``COM_DISARM_PRFLT`` s (PX4's 10) after arming on the ground when
  it has not flown and has nothing to fly (<= 0: never).
- GCS link loss: a GCS is any peer whose HEARTBEAT has a system id other than ours; after
  ``COM_DL_LOSS_T`` s without one (once one was seen), ``NAV_DLL_ACT`` decides: continue
  (default), hold, return or land; never overriding a landing already under way. The
  mode is not restored when the link comes back (PX4 neither).
- Commands are answered in the same call. A retry of an accepted action (same sender,
  command and parameters within 2 s, and for COMMAND_LONG ``confirmation`` > 0, which
  MAVSDK counts up on its resends) is ACCEPTED again without being executed again; every
  handler is idempotent besides (arming when armed, a mode already in force). Requests
  (REQUEST_MESSAGE and friends) are always served again: a retry means the answer was
  lost.
- MAV_CMD_INJECT_FAILURE (PX4's ``failure motor off -i 3``; MAVSDK's failure plugin):
  rotors only (FAILURE_UNIT_SYSTEM_MOTOR, types OK, OFF and SLOW, instance 1..6 or 0 for
  all); ACCEPTED with a STATUSTEXT saying what, UNSUPPORTED for another unit or type,
  DENIED for another instance or while ``SYS_FAILURE_EN`` is 0 (hexlink's default 1, PX4's
  0), each with its sentence (:mod:`hexlink.vehicle.failure_injection`). A retry is a retry
  as for any action.
- Telemetry as PX4 sends it (:mod:`hexlink.vehicle.reporter`): motor outputs normalised
  (ACTUATOR_OUTPUT_STATUS) and as PWM (SERVO_OUTPUT_RAW), VFR_HUD, ALTITUDE streamed;
  CURRENT_MODE when asked for (the common dialect lacks it); PROTOCOL_VERSION and
  AVAILABLE_MODES on request; a PING with target 0 is
  answered to its sender; DO_SET_STANDARD_MODE sets the standard modes flown.
- Signing (``require_signing``): unsigned or wrongly signed messages that could change
  anything are dropped and counted in :attr:`Vehicle.refused_unsigned` (a STATUSTEXT at
  most every 5 s says so); harmless reads are answered (:func:`hexlink.signing.is_harmless`).
  Only signed HEARTBEATs count for link-loss detection, or a stranger could hold off the
  failsafe.
- The state is invalid while ``observe`` gets None (or NaN), or when it has not been
  called for 0.5 s: SYS_STATUS health clears, HEARTBEAT shows CRITICAL when armed, one
  STATUSTEXT says so; the plan is kept (there is nothing better to fly without a state).
"""

from hexlink.vehicle.commander import FORCE_MAGIC
from hexlink.vehicle.facade import DEFAULT_HOME, HANDLED_MESSAGES, Vehicle
from hexlink.vehicle.failure_injection import FailureInjected
from hexlink.vehicle.modes import Mode, custom_mode_of, mode_of_custom

__all__ = [
    "DEFAULT_HOME",
    "FORCE_MAGIC",
    "HANDLED_MESSAGES",
    "FailureInjected",
    "Mode",
    "Vehicle",
    "custom_mode_of",
    "mode_of_custom",
]
