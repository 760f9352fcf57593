"""The companion process: plant link, vehicle state machine, controller and GCS link.

:class:`Companion` wires them (DESIGN.md section 1): every plant state (ODOMETRY) becomes a
:class:`~hexlink.state.VehicleState`; the vehicle's :class:`~hexlink.flight_plan.FlightPlan`
says what to fly; a new ``plan.epoch`` rebuilds the controller on a route from where the
vehicle is through ``plan.waypoints``; the controller's thrusts go back to the plant as
HIL_ACTUATOR_CONTROLS stamped with the state's ``time_usec``; ``vehicle.observe`` hears the
result and what it, ``handle`` and ``tick`` return goes to the ground stations.

Rules that matter
-----------------
* One answer per plant time: a re-sent state (same ``time_usec``) gets the very same
  packet again, never a second controller step, so packet loss cannot change a lockstep
  flight. ``flags`` bit 0 (lockstep) is always set: the companion answers every state it
  is given, which is all lockstep asks of it; the plant decides the mode.
* Clock (DESIGN.md section 3): the companion's clock is the last plant time it saw. While
  the plant is silent it runs on the wall clock (heartbeats and timeouts go on), and it
  never goes back: when the plant returns, or restarts at t = 0, an offset keeps it
  monotonic (zero in any uninterrupted run, where clock = plant time exactly).
* Plant silence (no state for ``silence_s``, 0.3 s wall): the state is invalid, so
  ``vehicle.observe(None, ...)`` is called (every 0.1 s while it lasts), one line goes to
  stderr and a STATUSTEXT to the ground stations; the same again when states return. A
  restarted plant (ODOMETRY's ``reset_counter`` changed, or its time went back) is
  reported and the controller is rebuilt from where the vehicle now is.
* ``--log``: a .tlog of both links, every packet in and out exactly as on the wire (a
  re-sent state and its re-sent answer appear twice with the same ``time_usec``),
  timestamped with the companion's clock in microseconds, i.e. plant time (the reader's
  and the replay's clock, DESIGN.md section 8).

* Parameters take effect in flight: when ``vehicle.params.version`` changes, the planar
  controller is rebuilt with the new gains (``dataclasses.replace``, which re-runs its
  ``__post_init__`` and so its cached plan and constants) on the same route and memory, so
  the flight goes on without a jolt. A plan is never rebuilt for a parameter (a new route
  starts its reference from rest). The omni controllers have no MAVLink parameters yet.

The vehicle is :class:`hexlink.vehicle.Vehicle` (:func:`make_vehicle`).
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import math
import select
import signal
import sys
import time
from collections.abc import Callable
from typing import NamedTuple

from hexlink.airframe import Airframe, OmniHexParams, load_airframe
from hexlink.controllers import (
    ControlStep,
    check_controller,
    control_step,
    controller_names,
    default_controller,
    make_controller,
    with_params,
)
from hexlink.flight_plan import FlightPlan, FlightProgress, PlanKind, VehicleProtocol
from hexlink.link import (
    DEFAULT_HOST,
    GCS_PORT,
    PLANT_PORT,
    QGC_PORT,
    Address,
    MessageLayout,
    UdpEndpoint,
    mavlink,
    parse_address,
)
from hexlink.log_preamble import params_marker_messages, plan_marker_messages, preamble_messages
from hexlink.mission.items import Mission
from hexlink.navigation import mission_to_waypoints
from hexlink.params import Params
from hexlink.plant_link import normalized_controls, state_from_odometry
from hexlink.state import VehicleState
from hexlink.tlog import TlogWriter
from hexlink.vehicle import Vehicle

__all__ = [
    "OMNI_CONTROLLER_NAMES",
    "Companion",
    "ControlStep",
    "StepRecord",
    "add_arguments",
    "check_controller",
    "control_step",
    "default_controller",
    "freeze_startup_objects",
    "make_controller",
    "make_vehicle",
    "normalized_controls",
    "run",
    "state_from_odometry",
    "with_params",
]

OMNI_CONTROLLER_NAMES = controller_names("omni-hex")
_ODOMETRY = mavlink.MAVLINK_MSG_ID_ODOMETRY
_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_LOCKSTEP = mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
_SILENT_OBSERVE_S = 0.1
_MAX_BACKLOG = 5  # real time: states queued beyond this many are logged, not stepped
_TICK_US = 20_000  # vehicle.tick at 50 Hz of companion clock
_ZERO_CONTROLS = (0.0,) * 16
# A flood of datagrams must not starve the timers (heartbeats, silence): the rest waits for
# the next pass of the loop.
_MAX_DATAGRAMS_PER_PASS = 256
_ODOMETRY_LAYOUT = MessageLayout(mavlink.MAVLink_odometry_message)
_CONTROLS_LAYOUT = MessageLayout(mavlink.MAVLink_hil_actuator_controls_message)


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


# --- vehicles -----------------------------------------------------------------------------


def make_vehicle(airframe: Airframe, home: tuple[float, float, float] | None = None, *,
                 require_signing: bool = False) -> Vehicle:
    """The vehicle state machine for ``airframe``, landed at ``home`` (PX4's default if None).

    ``require_signing``: refuse unsigned messages that would change anything (the GCS link
    then has a signing key).
    """
    if home is None:
        return Vehicle(airframe.kind, require_signing=require_signing)
    return Vehicle(airframe.kind, tuple(home), require_signing=require_signing)


# --- the companion ------------------------------------------------------------------------


def freeze_startup_objects() -> None:
    """Keep what exists now (modules, pymavlink's tables) out of every full garbage
    collection: a full pass over them takes about 17 ms, four control periods at 4x real
    time, and it comes at random. Objects made later are collected as usual."""
    gc.collect()
    gc.freeze()


class StepRecord(NamedTuple):
    """One control step as the companion took it (for the launcher's trace and tests)."""

    state: VehicleState
    thrusts_n: list[float]
    info: object | None  # the controller's step info (None: motors off, no controller step)
    progress: FlightProgress | None
    plan: FlightPlan
    controller: object | None


class Companion:
    """The companion's loop over two links (see the module docstring for the rules).

    Parameters
    ----------
    vehicle : a :class:`~hexlink.flight_plan.VehicleProtocol` (the state machine).
    airframe : the controller's model of the airframe.
    controller_name : ``lelkov``/``path`` (planar), ``lyapunov``/``lyapunov-di`` (omni).
    plant_link : endpoint for the plant link (an ephemeral port is fine).
    plant_address : where the plant listens.
    gcs_link : endpoint ground stations talk to, or None.
    log : a TlogWriter for both links, or None.
    on_state : ``on_state(state, now_s)`` before each control step (the launcher arms here).
    on_step : ``on_step(StepRecord)`` after each control step.
    """

    def __init__(
        self,
        vehicle: VehicleProtocol,
        airframe: Airframe,
        controller_name: str | None = None,
        *,
        plant_link: UdpEndpoint,
        plant_address: Address,
        gcs_link: UdpEndpoint | None = None,
        log: TlogWriter | None = None,
        control_period_s: float = 0.004,
        silence_s: float = 0.3,
        say: Callable[[str], None] = _stderr,
        on_state: Callable[[VehicleState, float], None] | None = None,
        on_step: Callable[[StepRecord], None] | None = None,
        wall_clock: Callable[[], float] = time.monotonic,
        airframe_name: str | None = None,
    ):
        self.vehicle = vehicle
        self.airframe = airframe
        # What the log's preamble names, so that replay can rebuild the controller. A
        # custom .toml airframe is recorded by its kind (its numbers are not in the log).
        self.airframe_name = airframe_name or airframe.kind
        self.controller_name = controller_name or default_controller(airframe)
        check_controller(airframe, self.controller_name)
        self.plant_link = plant_link
        self.plant_address = tuple(plant_address)
        self.gcs_link = gcs_link
        self.log = log
        self.control_period_s = control_period_s
        self.silence_s = silence_s
        self.say = say
        self.on_state = on_state
        self.on_step = on_step
        self._wall = wall_clock
        # Controller for the plan epoch it was built for.
        self.controller = None
        self._memory = None
        self._built_epoch: int | None = None
        self._params_version: int | None = None  # vehicle.params.version the gains are from
        # Plant link.
        self.states_received = 0
        self.bad_states = 0
        self.last_state: VehicleState | None = None
        self._answered_us = -1
        self._answer: bytes | None = None
        self._reset_counter: int | None = None  # ODOMETRY's: a change means a new plant
        self._last_state_wall: float | None = None
        self._silent = False
        self._next_silent_observe = 0.0
        self._next_plant_heartbeat = -math.inf
        # Clock: integer microseconds, plant time + offset (see the module docstring).
        self._now_us = 0
        self._offset_us = 0
        self._last_plant_us = 0
        self._last_tick_us = -_TICK_US
        self._poller = _Poller(plant_link, gcs_link)
        self._started_wall = wall_clock()
        self._said_waiting = False
        self._preamble_key = None
        self._write_preamble(force=True)  # a log stands on its own (DESIGN.md section 8)

    # --- clock --------------------------------------------------------------------------

    @property
    def now_s(self) -> float:
        """The companion's clock (plant time while the plant talks), seconds."""
        return self._now_us / 1e6

    def _clock_from_plant(self, time_us: int) -> None:
        now = time_us + self._offset_us
        if now < self._now_us:  # the plant came back behind us (paused, restarted)
            self._offset_us += self._now_us - now
            now = self._now_us
        self._now_us = now
        self._last_plant_us = time_us

    def _clock_from_wall(self, wall: float) -> None:
        if self._last_state_wall is None:
            return
        now = self._last_plant_us + self._offset_us + int((wall - self._last_state_wall) * 1e6)
        self._now_us = max(self._now_us, now)

    # --- loop ---------------------------------------------------------------------------

    def run(self, should_stop: Callable[[], bool], max_wait_s: float = 0.05) -> None:
        """Serve both links until ``should_stop()`` (checked at least every ``max_wait_s``)."""
        freeze_startup_objects()
        while not should_stop():
            self.run_once(max_wait_s)

    def run_once(self, max_wait_s: float = 0.05) -> None:
        """Wait (at most ``max_wait_s``) for traffic, act on it, then on the timers."""
        wall = self._wall()
        timeout = min(max_wait_s, max(0.0, self._next_plant_heartbeat - wall))
        plant_ready, gcs_ready = self._poller.wait(timeout)
        if plant_ready:
            self._drain_plant()
        if gcs_ready:
            self._drain_gcs()
        self._timers(self._wall())

    def _drain_plant(self) -> None:
        """Everything waiting on the plant link, in order: each new state gets one control
        step (the controllers are fixed-rate: a state skipped is a period they never see,
        which stretches their time), up to the last ``_MAX_BACKLOG`` when far behind."""
        datagrams: list[tuple[list[bytes], tuple | None]] = []
        for _ in range(_MAX_DATAGRAMS_PER_PASS):
            got = self.plant_link.receive_nowait()
            if got is None:
                break
            fields = None
            for packet in got[0]:
                if packet.msgid == _ODOMETRY:
                    fields = _ODOMETRY_LAYOUT.unpack(packet.raw)
            datagrams.append(([p.raw for p in got[0]], fields))
        fresh = [i for i, (_, f) in enumerate(datagrams) if f is not None and f[0] != self._answered_us]
        keep = set(fresh[-_MAX_BACKLOG:])
        for i, (raws, fields) in enumerate(datagrams):
            state = None if fields is None else state_from_odometry(fields)
            if fields is not None and state is None:
                self.bad_states += 1
            if state is None:
                self._log_all(raws)
            elif fields[0] == self._answered_us:
                self._on_resent_state(raws)
            elif i in keep:
                self._on_state(fields[0], state, raws, fields[58])
            else:
                self._log_all(raws)  # too far behind to be worth a step

    def _log_all(self, raws: list) -> None:
        if self.log is not None:
            for raw in raws:
                self.log.write(raw, self._now_us)

    def _heard_plant(self, time_s: float) -> None:
        self.states_received += 1
        self._last_state_wall = self._wall()
        if self._silent:
            self._silent = False
            self._report(f"plant state is back at t = {time_s:.3f} s", mavlink.MAV_SEVERITY_INFO)

    def _on_resent_state(self, raws: list) -> None:
        """A re-sent state (lockstep, the answer was lost or late): the same answer again."""
        self._heard_plant(self._answered_us / 1e6)
        self._log_all(raws)
        if self._answer is not None:
            self._send_plant(self._answer)

    def _on_state(self, time_us: int, state: VehicleState, raws: list, reset_counter: int) -> None:
        self._heard_plant(state.time_s)
        restarted = self._reset_counter is not None and reset_counter != self._reset_counter
        if restarted or time_us < self._answered_us:
            self._report(f"the plant restarted (t = {state.time_s:.3f} s, was {self._answered_us / 1e6:.3f} s): "
                         "flying on from where the vehicle is", mavlink.MAV_SEVERITY_WARNING)
            self._built_epoch = None
        self._reset_counter = reset_counter
        self._clock_from_plant(time_us)
        self._log_all(raws)
        self.last_state = state
        now = self.now_s
        if self.on_state is not None:
            self.on_state(state, now)
        self._control_step(time_us, state, now)

    def _control_step(self, time_us: int, state: VehicleState, now: float) -> None:
        plan = self.vehicle.plan
        if plan.epoch != self._built_epoch:
            self._rebuild(plan, state)
        params = self._params()
        if params is not None and params.version != self._params_version:
            # Gains changed in flight: same route and memory, new gains.
            self._params_version = params.version
            if self.controller is not None:
                self.controller = with_params(self.controller, params)
                self._log_messages(params_marker_messages(params))
                self._preamble_key = None
        thrusts, self._memory, info, progress, flying = control_step(self.controller, self._memory, plan, state)
        controls = normalized_controls(thrusts, self.airframe) + list(_ZERO_CONTROLS[:10]) if flying else _ZERO_CONTROLS
        self._answer = self.plant_link.pack_fast(
            _CONTROLS_LAYOUT, time_us, _LOCKSTEP, *controls, _ARMED if flying else 0)
        self._answered_us = time_us
        self._send_plant(self._answer)
        self._to_gcs(self.vehicle.observe(state, thrusts, progress, now))
        if self.on_step is not None:
            self.on_step(StepRecord(state, thrusts, info, progress, plan, self.controller))
        if self._now_us - self._last_tick_us >= _TICK_US:
            self._tick()

    def _rebuild(self, plan: FlightPlan, state: VehicleState) -> None:
        self._built_epoch = plan.epoch
        # Replay rebuilds the same controller from these: logged after the state that
        # caused the rebuild and before the answer to it.
        self._write_preamble()
        self._log_messages(plan_marker_messages(plan, state.position_ned_m))
        if not plan.armed or plan.kind == PlanKind.IDLE:
            self.controller = self._memory = None
            return
        params = self._params()
        self.controller = make_controller(self.airframe, self.controller_name, state.position_ned_m,
                                          plan.waypoints, self.control_period_s, params)
        self._params_version = None if params is None else params.version
        self._memory = self.controller.initial_memory(state)

    def _log_messages(self, messages) -> None:
        if self.log is not None:
            for msg in messages:
                self.log.write(msg, self._now_us)

    def _write_preamble(self, force: bool = False) -> None:
        """Airframe, controller, parameters, mission and home into the log, whenever they
        changed since the last time (hexlink.log_preamble)."""
        if self.log is None:
            return
        vehicle, params = self.vehicle, self._params()
        mission = getattr(vehicle, "mission", ())
        home = tuple(getattr(vehicle, "home", (0.0, 0.0, 0.0)))
        # repr, not ==: NaN mission params never compare equal.
        key = (None if params is None else params.version, repr(mission), home)
        if force or key != self._preamble_key:
            self._preamble_key = key
            self._log_messages(preamble_messages(self.airframe_name, self.controller_name, params,
                                                 mission, home, self.control_period_s))

    def _params(self) -> Params | None:
        # A VehicleProtocol need not have parameters (test doubles); Vehicle always does.
        return getattr(self.vehicle, "params", None)

    def _send_plant(self, data: bytes) -> None:
        self.plant_link.send_bytes(data, self.plant_address)
        if self.log is not None:
            self.log.write(data, self._now_us)

    # --- ground stations ----------------------------------------------------------------

    def _drain_gcs(self) -> None:
        link = self.gcs_link
        for _ in range(_MAX_DATAGRAMS_PER_PASS):
            got = link.receive_nowait()
            if got is None:
                return
            packets, address = got
            for packet in packets:
                if self.log is not None:
                    self.log.write(packet.raw, self._now_us)
                if packet.msg is not None:
                    self._reply(self.vehicle.handle(packet.msg, self.now_s), packet.sysid, address)

    def _reply(self, messages: list, sysid: int, address: Address) -> None:
        """Replies addressed to the sender go to the address it wrote from only (another
        station has no use for them, and a 1000-item upload would double the traffic);
        the rest (STATUSTEXT, MISSION_CURRENT, ...) go to every station."""
        for msg in messages:
            if getattr(msg, "target_system", 0) == sysid and sysid != 0:
                data = self.gcs_link.send(msg, address)
                if self.log is not None:
                    self.log.write(data, self._now_us)
            else:
                self._to_gcs([msg])

    def _to_gcs(self, messages: list) -> None:
        if not messages or self.gcs_link is None:
            return
        for msg in messages:
            data = self.gcs_link.broadcast(msg)
            if self.log is not None:
                self.log.write(data, self._now_us)

    def _report(self, text: str, severity: int) -> None:
        """One line on stderr and a STATUSTEXT to the ground stations."""
        self.say(f"hexlink companion: {text}")
        if self.gcs_link is not None:
            self._to_gcs([self.gcs_link.mav.statustext_encode(severity, text.encode()[:50])])

    # --- timers -------------------------------------------------------------------------

    def _timers(self, wall: float) -> None:
        if wall >= self._next_plant_heartbeat:
            self._next_plant_heartbeat = wall + 1.0
            msg = self.plant_link.mav.heartbeat_encode(
                mavlink.MAV_TYPE_HEXAROTOR, mavlink.MAV_AUTOPILOT_PX4,
                mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0, mavlink.MAV_STATE_ACTIVE)
            self._send_plant(self.plant_link.pack(msg))
        last = self._last_state_wall
        if last is None and not self._said_waiting and wall - self._started_wall > self.silence_s:
            self._said_waiting = True
            host, port = self.plant_address
            self.say(f"hexlink companion: waiting for the plant at {host}:{port} (no state yet)")
        if last is not None and wall - last > self.silence_s:
            self._clock_from_wall(wall)
            if not self._silent:
                self._silent = True
                host, port = self.plant_address
                self._report(f"no state from the plant at {host}:{port} for {self.silence_s:g} s: "
                             "state invalid", mavlink.MAV_SEVERITY_WARNING)
            if wall >= self._next_silent_observe:
                self._next_silent_observe = wall + _SILENT_OBSERVE_S
                self._to_gcs(self.vehicle.observe(None, [0.0] * 6, None, self.now_s))
        if self._now_us - self._last_tick_us >= _TICK_US:
            self._tick()

    def _tick(self) -> None:
        self._last_tick_us = self._now_us
        self._to_gcs(self.vehicle.tick(self.now_s))

    @property
    def plant_silent(self) -> bool:
        """True while the plant has been silent for ``silence_s`` (or never spoke)."""
        return self._silent or self._last_state_wall is None


class _Poller:
    """Wait on the plant and GCS sockets at once (one poll object, built once)."""

    def __init__(self, plant: UdpEndpoint, gcs: UdpEndpoint | None):
        self._poll = select.poll()
        self._plant_fd = plant.fileno()
        self._poll.register(self._plant_fd, select.POLLIN)
        if gcs is not None:
            self._poll.register(gcs.fileno(), select.POLLIN)

    def wait(self, timeout_s: float) -> tuple[bool, bool]:
        plant = gcs = False
        for fd, _ in self._poll.poll(timeout_s * 1000.0):
            if fd == self._plant_fd:
                plant = True
            else:
                gcs = True
        return plant, gcs


# --- the command --------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--plant", default=f"{DEFAULT_HOST}:{PLANT_PORT}", metavar="HOST:PORT",
                        help="where the plant listens (default: %(default)s)")
    parser.add_argument("--gcs-port", type=int, default=GCS_PORT, metavar="N",
                        help="UDP port for ground stations on 127.0.0.1 (default: %(default)s)")
    parser.add_argument("--airframe", default="planar-hex",
                        help="planar-hex, omni-hex or a path to an airframe .toml (default: %(default)s)")
    parser.add_argument("--controller", default=None,
                        help="lelkov or path (planar-hex; default path), lyapunov or lyapunov-di "
                             "(omni-hex; default lyapunov)")
    parser.add_argument("--gcs-bind", default=DEFAULT_HOST, metavar="HOST",
                        help="address the GCS port listens on (default: %(default)s; 0.0.0.0 for "
                             "ground stations on other machines)")
    parser.add_argument("--signing-key", metavar="FILE",
                        help="MAVLink 2 signing: a file holding the passphrase (key = its SHA-256, as "
                             "MAVProxy's); everything sent is signed, unsigned changing messages are refused")
    parser.add_argument("--log", metavar="FILE.tlog", help="record both links to FILE.tlog")
    parser.add_argument("--mission", metavar="FILE",
                        help="fly FILE (.plan or QGC WPL 110) as soon as the plant answers, "
                             "without a ground station")


def load_airframe_or_fail(name: str) -> Airframe:
    return load_airframe(name)


def open_gcs_link(port: int, signing_key: bytes | None = None, host: str = DEFAULT_HOST) -> UdpEndpoint:
    """The GCS endpoint on ``host``:``port`` (127.0.0.1 unless asked: a ground station on
    another machine is an explicit choice), pushing to QGroundControl's 127.0.0.1:14550.

    With ``signing_key`` everything sent is signed and received messages are marked
    signed or not; the vehicle (``require_signing``) decides what to refuse.
    """
    push = () if port == QGC_PORT else ((DEFAULT_HOST, QGC_PORT),)
    return UdpEndpoint((host, port), push_to=push, signing_key=signing_key)


def open_plant_link() -> UdpEndpoint:
    """An ephemeral plant-side endpoint that decodes only what the companion reads."""
    return UdpEndpoint((DEFAULT_HOST, 0), decode_ids=(mavlink.MAVLINK_MSG_ID_STATUSTEXT,))


def run(args: argparse.Namespace) -> int:
    airframe = load_airframe_or_fail(args.airframe)
    controller = args.controller or default_controller(airframe)
    check_controller(airframe, controller)
    plant_address = parse_address(args.plant)
    mission = None
    if args.mission:
        from hexlink.mission.files import load_mission

        mission = load_mission(args.mission)
        # Refused here in one sentence, not at the first state: the vehicle checks it again.
        mission_to_waypoints(mission, attitude_items=isinstance(airframe, OmniHexParams))
    stop = {"now": False}

    def on_signal(signum, frame) -> None:
        stop["now"] = True

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with contextlib.ExitStack() as stack:
            key = None
            if args.signing_key:
                from hexlink.signing import load_signing_key

                key = load_signing_key(args.signing_key)
            gcs = stack.enter_context(open_gcs_link(args.gcs_port, key, args.gcs_bind))
            plant = stack.enter_context(open_plant_link())
            # Opened once both ports are ours: a port in use leaves no empty log behind.
            log = stack.enter_context(TlogWriter(args.log)) if args.log else None
            vehicle = make_vehicle(airframe, None if mission is None else mission.home,
                                   require_signing=key is not None)
            starter = _MissionStarter(vehicle, mission) if mission is not None else None
            companion = Companion(vehicle, airframe, controller, airframe_name=args.airframe, plant_link=plant, plant_address=plant_address,
                                  gcs_link=gcs, log=log, on_state=starter)
            host, port = plant_address
            _stderr(f"hexlink companion: {airframe.kind} with {controller}, plant {host}:{port}, "
                    f"ground stations on {gcs.address[0]}:{gcs.address[1]} (Ctrl-C to stop)")
            companion.run(lambda: stop["now"])
            _stderr(f"hexlink companion: stopped at t = {companion.now_s:.3f} s after "
                    f"{companion.states_received} states; GCS link {gcs.counters.bad_packets} bad packets, "
                    f"plant link {plant.counters.bad_packets} bad packets")
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 0


class _MissionStarter:
    """``on_state`` hook: load, arm and start a mission at the first state it can."""

    def __init__(self, vehicle: VehicleProtocol, mission: Mission):
        self.vehicle = vehicle
        self.started = False
        self.refusal: str | None = None
        vehicle.load_mission(mission)

    def __call__(self, state: VehicleState, now_s: float) -> None:
        if self.started:
            return
        self.vehicle.observe(state, [0.0] * 6, None, now_s)  # it arms only with a valid state
        refusal = self.vehicle.arm(now_s) or self.vehicle.start_mission(now_s) or ""
        if refusal and refusal != self.refusal:
            _stderr(f"hexlink companion: the vehicle refused the mission: {refusal}")
        self.refusal = refusal
        self.started = not refusal
