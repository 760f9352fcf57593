"""The companion's core, sans-IO: plant states in, controls out, the vehicle, the ground stations.

:class:`CompanionCore` wires them (docs/architecture.md) without owning a socket or a clock:
every plant state (ODOMETRY) becomes a :class:`~hexlink.state.VehicleState`; the vehicle's
:class:`~hexlink.flight_plan.FlightPlan` says what to fly; a new ``plan.epoch`` rebuilds the
controller on a route from where the vehicle is through ``plan.waypoints``; the
controller's thrusts go back to the plant as HIL_ACTUATOR_CONTROLS stamped with the state's
``time_usec``; ``vehicle.observe`` hears the result and what it, ``handle`` and ``tick``
return goes to the ground stations. It is driven by three calls, each returning what to
send and where (:class:`Send`, as ``sim.plant.PlantServer.handle`` returns its datagrams):

* :meth:`CompanionCore.on_plant` with the datagrams that came from the plant;
* :meth:`CompanionCore.on_gcs` with one datagram's packets from a ground station;
* :meth:`CompanionCore.tick` whenever the loop wakes (heartbeats, silence, vehicle timers).

The socket loop (:mod:`hexlink.companion.loop`) and the golden-log recorder
(``tests/make_golden_logs.py``, joined to ``sim.plant.PlantServer`` without sockets) are
two drivers of the same core.

Rules that matter
-----------------
* One answer per plant time: a re-sent state (same ``time_usec``) gets the very same
  packet again, never a second controller step, so packet loss cannot change a lockstep
  flight. ``flags`` bit 0 (lockstep) is always set (:func:`hexlink.plant_link.pack_controls`).
* Backlog (real time): of the new states handed in one :meth:`~CompanionCore.on_plant`
  call, only the last ``_MAX_BACKLOG`` are stepped (the controllers are fixed-rate: a state
  skipped is a period they never see); the older ones are logged, not stepped.
* Clock (docs/plant-link.md, :mod:`hexlink.companion.clock`): the last plant time seen,
  on the wall clock while the plant is silent, never going back (= plant time in any
  uninterrupted run). The vehicle hears it as ``now_s`` and, for what ground stations
  time themselves (link loss, streams, retries), the ground-station clock as ``gcs_s``:
  wall seconds since the core started (README, "Time").
* Plant silence (no state for ``silence_s``, 0.3 s wall): the state is invalid, so
  ``vehicle.observe(None, ...)`` is called (every 0.1 s while it lasts), one line goes to
  ``say`` and a STATUSTEXT to the ground stations; the same again when states return. A
  restarted plant (ODOMETRY's ``reset_counter`` changed, or its time went back) is
  reported and the controller is rebuilt from where the vehicle now is.
* The log (``log``, a :class:`~hexlink.tlog.TlogWriter` or anything with
  ``write(data, time_us)``): both links, every packet in and out exactly as on the wire (a
  re-sent state and its re-sent answer appear twice with the same ``time_usec``),
  timestamped with the companion's clock in microseconds, i.e. plant time (the reader's
  and the replay's clock, docs/plant-link.md#logs). The hexlink preamble
  (:mod:`hexlink.log_preamble`) opens it and is written again whenever what it says
  changed; a plan marker follows the state that caused each rebuild, a gains marker each
  change of gains, both before the answer to that state (what replay rebuilds from).
* Parameters take effect in flight: when ``vehicle.params.version`` changes, the
  controller takes the new gains on the same route and memory, without a jolt; a plan is
  never rebuilt for a parameter (:mod:`hexlink.companion.controller_slot`).
* Rotor failures (MAV_CMD_INJECT_FAILURE from a ground station, accepted by the vehicle:
  ``vehicle.pop_events()`` after each ground-station datagram): at the next control step,
  before the controller steps, each rotor's failure is recorded in
  :attr:`~CompanionCore.reported_failures` and handed to
  :meth:`~CompanionCore.controller_failure_report` (the fault-tolerant control's seam),
  then sent to the plant in the datagram of that step's answer, before the controls
  (:func:`hexlink.plant_link.pack_motor_injection`), so that the plant applies it from that
  state's time: in lockstep, the same control step gives the same flight on every run. A
  re-sent state gets that same answer, injection included; an injection the plant has not
  acknowledged (COMMAND_ACK) after 0.1 s of plant time rides on the next answer again
  (``confirmation`` counting), at most five times, after which the core says so; a refusal
  by the plant is said (a line to ``say`` and a STATUSTEXT). A restarted plant starts with
  whole rotors: what was injected into the old one is not sent again.

Priorities
----------
The control step (the newest state in, the controls out) is :meth:`~CompanionCore.on_plant`
alone, and its answer to the plant is always the first :class:`Send` it returns;
ground-station work is :meth:`~CompanionCore.on_gcs`, which never steps the controller. The
loop (:mod:`hexlink.companion.loop`) serves the plant first and gives the ground stations a
bounded time budget per control period; the core bounds what each ground-station message
costs and paces what goes back (:mod:`hexlink.companion.ground_stations`: urgent traffic at
once, answers paced per destination, one parameter list per link, floods shed).

With no ground-station traffic nothing is queued, so lockstep flights and logs are what
they were, byte for byte.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Collection, Iterable, Sequence
from typing import Any, NamedTuple, cast

from hexlink.airframe import Airframe
from hexlink.battery_link import read_battery_status
from hexlink.companion.clock import CompanionClock
from hexlink.companion.controller_slot import ControllerSlot
from hexlink.companion.flight_log import FlightLog, LogSink, PreambleFacts
from hexlink.companion.flood import (
    DEFAULT_FLOOD_BURST,
    DEFAULT_FLOOD_RATE_HZ,
)
from hexlink.companion.ground_stations import (
    RELEASE_PER_CALL,
    GroundStationFigures,
    GroundStations,
    Link,
    Send,
)
from hexlink.companion.injections import FailureReport, InjectionRelay
from hexlink.companion.log_store import TlogStore
from hexlink.companion.pacing import (
    DEFAULT_GCS_BURST_BYTES,
    DEFAULT_GCS_QUEUE_DATAGRAMS,
    DEFAULT_GCS_RATE_BYTES_PER_S,
)
from hexlink.companion.plant_answers import PlantAnswers
from hexlink.companion.plant_intake import read_plant_datagrams
from hexlink.controllers import check_controller, default_controller
from hexlink.estimation.sensor_input import CompanionNavigation
from hexlink.estimation.stage import EstimationStage, preamble_tokens
from hexlink.flight_plan import FlightPlan, FlightProgress, VehicleProtocol
from hexlink.ground_contact import hover_thrust_n
from hexlink.motor_outputs import MotorRange
from hexlink.params import Params
from hexlink.plant_link import (
    odometry_reset_counter,
    odometry_time_us,
    pack_controls,
    pack_plant_heartbeat,
    state_from_odometry,
)
from hexlink.state import VehicleState
from hexlink.tlog import TlogWriter
from hexlink.vehicle import Vehicle
from hexlink.wire import Packet, mavlink

__all__ = ["CompanionCore", "FailureReport", "Link", "LogSink", "Send", "StepRecord", "make_vehicle"]

Address = tuple[str, int]

_MAX_BACKLOG = 5  # real time: states queued beyond this many are logged, not stepped
_ZERO_THRUSTS = (0.0,) * 6


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


class StepRecord(NamedTuple):
    """One control step as the companion took it (for the launcher's trace and tests)."""

    state: VehicleState
    thrusts_n: list[float]
    info: Any  # the controller's step info (None: motors off, no controller step)
    progress: FlightProgress | None
    plan: FlightPlan
    controller: Any
    # The plant's true state at that step (ODOMETRY), which estimate mode does not fly on
    # but a judge measures the flight by; the same as ``state`` in truth mode.
    truth: VehicleState | None = None


def make_vehicle(airframe: Airframe, home: tuple[float, float, float] | None = None, *,
                 require_signing: bool = False, system_id: int = 1) -> Vehicle:
    """The vehicle state machine for ``airframe``, landed at ``home`` (PX4's default if None),
    MAVLink system ``system_id`` (:mod:`hexlink.instances`).

    ``require_signing``: refuse unsigned messages that would change anything (the GCS link
    then has a signing key).
    """
    # The airframe's own thrust range, so that a custom airframe's motor outputs are
    # normalised by its limits (ACTUATOR_OUTPUT_STATUS, SERVO_OUTPUT_RAW).
    motors = MotorRange(airframe.thrust_min_n, airframe.thrust_max_n)
    hover = hover_thrust_n(airframe)  # the land detector's ground contact (hexlink.ground_contact)
    if home is None:
        return Vehicle(airframe.kind, system_id=system_id, require_signing=require_signing, motors=motors,
                       hover_thrust_n=hover)
    return Vehicle(airframe.kind, cast("tuple[float, float, float]", tuple(home)), system_id=system_id, require_signing=require_signing, motors=motors,
                   hover_thrust_n=hover)


class CompanionCore(GroundStationFigures):
    """The companion without sockets (see the module docstring for the rules).

    Parameters
    ----------
    vehicle : a :class:`~hexlink.flight_plan.VehicleProtocol` (the state machine).
    airframe : the controller's model of the airframe.
    controller_name : one of :func:`hexlink.controllers.controller_names` for the airframe
        (its default if None).
    plant_address : where the plant listens (every :data:`Link.PLANT` send goes there).
    plant_mav : pymavlink ``MAVLink`` whose identity and sequence number the plant-link
        packets take (the loop passes its endpoint's); a fresh system 1, component 1 if None.
    gcs_mav : the same for the GCS link (signing included), or None: no ground stations.
    gcs_push_to : addresses every broadcast also goes to (QGroundControl's 14550).
    log : a :class:`LogSink` for both links, or None.
    control_period_s : s, the controller's fixed period (recorded in the preamble).
    silence_s : s of wall time without a state before the plant is reported silent.
    say : where the one-line reports go (stderr).
    on_state : ``on_state(state, now_s)`` before each control step (the mission starter).
    on_step : ``on_step(StepRecord)`` after each control step.
    airframe_name : what the preamble names (a custom .toml airframe is recorded by kind).
    start_wall_s : wall time the core starts at (s); the first call's if None.
    gcs_rate_bytes_per_s : bytes/s each ground-station address may receive (the pacer's
        rate; urgent traffic counts against it, answers wait for it).
    gcs_burst_bytes : bytes a quiet destination may receive at once.
    gcs_queue_datagrams : answers that may wait per destination before new ones are dropped.
    flood_rate_hz, flood_burst : datagrams/s a source may send indefinitely, and beyond that
        at once, before it counts as a flood (:mod:`hexlink.companion.flood`).
    navigation : the navigation filter to fly on (``--state estimate``: the plant's HIL_SENSOR
        and HIL_GPS through it, :mod:`hexlink.estimation.sensor_input`); None: the
        plant's ODOMETRY, the truth.

    Attributes (figures; the ground stations' ``gcs_*`` are :class:`GroundStationFigures`')
    ---------------------------------------------------------------------------------------
    skipped_states : new states too far behind to be stepped (control periods missed).
    reported_failures : list of :class:`FailureReport`, every rotor failure learnt, oldest
        first (what a rebuilt fault-tolerant controller starts from).
    injections_sent, injections_acknowledged : failure injections sent to the plant (re-sends
        included) and the plant's COMMAND_ACKs accepting one.
    """

    def __init__(
        self,
        vehicle: VehicleProtocol,
        airframe: Airframe,
        controller_name: str | None = None,
        *,
        plant_address: Address,
        plant_mav=None,
        gcs_mav=None,
        gcs_push_to: Iterable[Address] = (),
        log: LogSink | None = None,
        control_period_s: float = 0.004,
        silence_s: float = 0.3,
        say: Callable[[str], None] = _stderr,
        on_state: Callable[[VehicleState, float], None] | None = None,
        on_step: Callable[[StepRecord], None] | None = None,
        airframe_name: str | None = None,
        start_wall_s: float | None = None,
        gcs_rate_bytes_per_s: float = DEFAULT_GCS_RATE_BYTES_PER_S,
        gcs_burst_bytes: float = DEFAULT_GCS_BURST_BYTES,
        gcs_queue_datagrams: int = DEFAULT_GCS_QUEUE_DATAGRAMS,
        flood_rate_hz: float = DEFAULT_FLOOD_RATE_HZ,
        flood_burst: float = DEFAULT_FLOOD_BURST,
        navigation: EstimationStage | None = None,
    ):
        self.vehicle = vehicle
        self.airframe = airframe
        # What the log's preamble names, so that replay can rebuild the controller. A
        # custom .toml airframe is recorded by its kind (its numbers are not in the log).
        self.airframe_name = airframe_name or airframe.kind
        self.controller_name = controller_name or default_controller(airframe)
        check_controller(airframe, self.controller_name)
        params = getattr(vehicle, "params", None)
        if isinstance(params, Params):
            params.serve_controller(self.controller_name)  # a baseline's own gains (px4)
        self.plant_address: Address = (plant_address[0], plant_address[1])
        self.plant_mav = plant_mav if plant_mav is not None else mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.log = log
        if isinstance(log, TlogWriter) and hasattr(vehicle, "log_store"):
            vehicle.log_store = TlogStore(log)  # the log protocol serves our own logs
        self.control_period_s = control_period_s
        self.silence_s = silence_s
        self.say = say
        self.on_state = on_state
        self.on_step = on_step
        self._out: list[Send] = []
        self._wall_s = 0.0 if start_wall_s is None else start_wall_s  # the last call's wall time
        # Clock: integer microseconds, plant time + offset (hexlink.companion.clock).
        # Estimate mode (issue 13): the filter between the plant's sensors and the controller.
        self.navigation = None if navigation is None else CompanionNavigation(navigation)
        self.clock = CompanionClock(silence_s, start_wall_s)
        self.flight_log = FlightLog(log, lambda: self.clock.now_us)
        # Controller for the plan epoch it was built for, gains from the parameters.
        self.slot = ControllerSlot(airframe, self.controller_name, control_period_s, self.flight_log,
                                   self._preamble_facts)
        # Figures (the golden-log recorder's summary and tests read them).
        self.states_received = 0
        self.bad_states = 0
        self.steps = 0  # controller steps: answers to distinct state times
        self.last_state: VehicleState | None = None
        self.last_truth: VehicleState | None = None  # the plant's ODOMETRY (estimate mode: not flown)
        self.skipped_states = 0
        # Rotor failures (module docstring).
        self._injections = InjectionRelay(lambda text, severity: self.gcs.report(text, severity))
        self._plant_system = 1  # the plant's system id (its states'), the injections' target
        # Ground-station link: pacing, the parameter list, floods (hexlink.companion.ground_stations).
        self.gcs = GroundStations(gcs_mav, gcs_push_to, out=self._out, log=self.flight_log.write, say=say,
                                  params=self._params, rate_bytes_per_s=gcs_rate_bytes_per_s,
                                  burst_bytes=gcs_burst_bytes, queue_datagrams=gcs_queue_datagrams,
                                  flood_rate_hz=flood_rate_hz, flood_burst=flood_burst,
                                  wall_s=0.0 if start_wall_s is None else start_wall_s)
        # Plant link.
        self._answers = PlantAnswers(self._out, self.plant_address, self.flight_log)  # one per plant time
        self._reset_counter: int | None = None  # ODOMETRY's: a change means a new plant
        self.flight_log.write_preamble(self._preamble_facts(), force=True)  # a log stands on its own

    # --- the three entry points ---------------------------------------------------------

    def on_plant(self, datagrams: Iterable[bytes | Sequence[Packet]], now_wall_s: float) -> list[Send]:
        """Everything that came from the plant since the last call, in order (each datagram
        as its bytes or its packets); returns what to send. Each new state gets one control
        step, up to the last ``_MAX_BACKLOG`` of them when far behind."""
        self._start(now_wall_s)
        batch, system = read_plant_datagrams(datagrams, self._injections.on_ack, self._on_battery)
        if system is not None:
            self._plant_system = system
        keep: Collection[int]
        if len(batch) == 1:  # lockstep: one datagram per call
            odometry = batch[0].odometry
            keep = (0,) if odometry is not None and odometry_time_us(odometry) != self._answers.answered_us else ()
        else:
            fresh = [i for i, d in enumerate(batch)
                     if d.odometry is not None and odometry_time_us(d.odometry) != self._answers.answered_us]
            keep = set(fresh[-_MAX_BACKLOG:])
        for i, (raws, fields, sensor, gps) in enumerate(batch):
            state = None if fields is None else state_from_odometry(fields)
            self.last_truth = state
            if (self.navigation is not None and state is not None
                    and odometry_time_us(cast("tuple[Any, ...]", fields)) != self._answers.answered_us):
                # Estimate mode: every new state's samples go through the filter (those too
                # far behind to step included), and the estimate is what is flown on.
                state = self.navigation.on_samples(sensor, gps)
            if fields is not None and state is None:
                self.bad_states += 1
            if state is None or fields is None:
                self.flight_log.write_all(raws)
            elif odometry_time_us(fields) == self._answers.answered_us:
                self._on_resent_state(raws, now_wall_s)
            elif i in keep:
                self._on_state(odometry_time_us(fields), state, raws, odometry_reset_counter(fields), now_wall_s)
            else:
                self.skipped_states += 1
                self.flight_log.write_all(raws)  # too far behind to be worth a step
        return self._flush()

    def on_signing_events(self, events: Sequence, now_wall_s: float) -> list[Send]:
        """What the GCS link's signing reported (:meth:`hexlink.link.UdpEndpoint.pop_signing_events`:
        a correctly signed packet dated more than a minute ahead of our clock, refused): a
        WARNING STATUSTEXT to the ground stations (and so the log) and one stderr line each."""
        self._start(now_wall_s)
        self.gcs.signing_events(events)
        return self._flush()

    def on_gcs(self, packets: Sequence[Packet], address: Address, now_wall_s: float) -> list[Send]:
        """One datagram's packets from the ground station at ``address`` (none for garbage);
        returns what may go out now (answers are paced: the rest waits for :meth:`paced` or
        :meth:`tick`). Every packet is logged; decoded ones (``msg`` not None) go to the
        vehicle, except PARAM_REQUEST_LIST, which starts or joins the link's list."""
        self._start(now_wall_s)
        self.gcs.receive(packets, address, self.vehicle, self.now_s, self.gcs_s)
        # A VehicleProtocol need not have events (test doubles); Vehicle has.
        pop = getattr(self.vehicle, "pop_events", None)
        if pop is not None:
            self._injections.take(pop())
        return self._flush()

    def gcs_admit(self, address: Address, now_wall_s: float) -> bool:
        """Before parsing a datagram from ``address``: False to shed it (its source floods
        and had its share, :meth:`hexlink.companion.flood.FloodMeter.admit`); it is counted
        (``gcs_flood_messages``, ``gcs_shed``) and must not be handed to :meth:`on_gcs`."""
        self.gcs.wall = now_wall_s
        return self.gcs.admit(address)

    def gcs_backlog(self, waiting: bool, now_wall_s: float) -> list[Send]:
        """The loop's word after a ground-station pass: ``waiting`` if it left datagrams
        unread (its budget ran out). Input left waiting for long is a flood
        (:meth:`hexlink.companion.flood.FloodMeter.backlog`); returns its report, if any."""
        self._start(now_wall_s)
        self.gcs.backlog(waiting)
        return self._flush()

    def paced(self, now_wall_s: float, max_datagrams: int | None = None) -> list[Send]:
        """Answers the bandwidth lets go at ``now_wall_s``, at most ``max_datagrams``
        (None: all it allows); the loop calls this after the ground stations' input."""
        self._start(now_wall_s)
        self.gcs.release(now_wall_s, max_datagrams)
        return self._flush()

    def next_paced_wall_s(self, now_wall_s: float) -> float | None:
        """Wall time (s) by which :meth:`paced` has something to send (None: nothing waits)."""
        return self.gcs.next_release_s(now_wall_s)

    # The ground-station figures, by the names the loop, the launcher and the tests read.

    def tick(self, now_wall_s: float, release: bool = True) -> list[Send]:
        """The timers at wall time ``now_wall_s`` (s): the plant heartbeat (1 Hz), plant
        silence, the vehicle's 50 Hz tick; returns what to send, with (``release``) a few
        paced answers (a loop that calls :meth:`paced` within its own budget says False)."""
        self._start(now_wall_s)
        wall = now_wall_s
        clock = self.clock
        if clock.heartbeat_due(wall):
            self._answers.send(pack_plant_heartbeat(self.plant_mav))
        host, port = self.plant_address
        if clock.waiting_too_long(wall):
            self.say(f"hexlink companion: waiting for the plant at {host}:{port} (no state yet)")
        begins, observe = clock.check_silence(wall)
        if begins:
            self.gcs.report(f"no state from the plant at {host}:{port} for {self.silence_s:g} s: "
                            "state invalid", mavlink.MAV_SEVERITY_WARNING)
        if observe:
            self.gcs.broadcast(self.vehicle.observe(None, list(_ZERO_THRUSTS), None, self.now_s, gcs_s=self.gcs_s))
        self._tick()
        if release:
            self.gcs.release(wall, RELEASE_PER_CALL)
        return self._flush()

    @property
    def next_timer_wall_s(self) -> float:
        """Wall time (s) by which :meth:`tick` has something to send (the plant heartbeat)."""
        return self.clock.next_heartbeat

    @property
    def plant_silent(self) -> bool:
        """True while the plant has been silent for ``silence_s`` (or never spoke)."""
        return self.clock.silent or self.clock.last_state_wall is None

    @property
    def now_s(self) -> float:
        """The companion's clock (plant time while the plant talks), seconds."""
        return self.clock.now_s

    @property
    def gcs_s(self) -> float:
        """The ground-station clock (wall seconds since the core started) at this call."""
        return self.clock.gcs_s(self._wall_s)

    def _start(self, wall: float) -> None:
        self._wall_s = wall
        self.clock.start(wall)
        self.gcs.begin(wall)

    # --- plant link ---------------------------------------------------------------------

    def _heard_plant(self, time_s: float, wall: float) -> None:
        self.states_received += 1
        if self.clock.heard(wall):
            self.gcs.report(f"plant state is back at t = {time_s:.3f} s", mavlink.MAV_SEVERITY_INFO)

    def _on_resent_state(self, raws: list[bytes], wall: float) -> None:
        """A re-sent state (lockstep, the answer was lost or late): the same answer again."""
        self._heard_plant(self._answers.answered_us / 1e6, wall)
        self.flight_log.write_all(raws)
        self._answers.resend()

    def _on_state(self, time_us: int, state: VehicleState, raws: list[bytes], reset_counter: int,
                  wall: float) -> None:
        self._heard_plant(state.time_s, wall)
        restarted = self._reset_counter is not None and reset_counter != self._reset_counter
        if restarted or time_us < self._answers.answered_us:
            self.gcs.report(f"the plant restarted (t = {state.time_s:.3f} s, was {self._answers.answered_us / 1e6:.3f} s): "
                         "flying on from where the vehicle is", mavlink.MAV_SEVERITY_WARNING)
            self.slot.forget_plan()
        self._reset_counter = reset_counter
        self.clock.from_plant(time_us)
        self.flight_log.write_all(raws)
        self.last_state = state
        now = self.now_s
        if self.navigation is not None and self.navigation.report is not None and hasattr(self.vehicle, "on_navigation"):
            # Before anything can arm on this state: the vehicle's preflight checks read it.
            self.gcs.broadcast(self.vehicle.on_navigation(self.navigation.report, now))
        if self.on_state is not None:
            self.on_state(state, now)
        self._control_step(time_us, state, now)

    def _control_step(self, time_us: int, state: VehicleState, now: float) -> None:
        vehicle = self.vehicle
        slot = self.slot
        plan = vehicle.plan
        slot.follow(plan, state, self._params())
        injections = self._injections
        if injections:
            for report in injections.due_reports(now):
                self.controller_failure_report(report.rotor, report.effectiveness, now)
        # Flown on the estimate, the ground band follows the filter's vertical uncertainty
        # (hexlink.ground_contact.ground_band_m), as the in-process runner's does.
        navigation = self.navigation
        nav_report = None if navigation is None else navigation.report
        sigma = 0.0 if nav_report is None else nav_report.status.pos_vert_accuracy_m
        thrusts, info, progress, flying = slot.step(plan, state, sigma)
        controls = pack_controls(self.plant_mav, time_us, thrusts, self.airframe, flying)
        self.steps += 1
        self._answers.answer(time_us, [*injections.packets(self.plant_mav, self._plant_system, self.clock.now_us),
                                       controls] if injections else [controls])
        self.gcs.broadcast(vehicle.observe(state, thrusts, progress, now, gcs_s=self.gcs_s))
        if info is not None and getattr(info, "fault_new", False) and hasattr(vehicle, "on_rotor_failure"):
            # A rotor failure found or taken in by the controller: the vehicle says so and,
            # where the response lands, switches to LAND (the next step rebuilds for it).
            self.gcs.broadcast(vehicle.on_rotor_failure(info.fault_response, now))
        if self.on_step is not None:
            self.on_step(StepRecord(state, thrusts, info, progress, plan, slot.controller, self.last_truth))
        self._tick()

    def _on_battery(self, values: tuple) -> None:
        """The plant's BATTERY_STATUS: to the vehicle (:mod:`hexlink.battery_link`)."""
        observe = getattr(self.vehicle, "observe_battery", None)  # a test double may have none
        reading = read_battery_status(values)
        if observe is not None and reading is not None:
            self.gcs.broadcast(observe(reading, self.now_s))

    # --- rotor failures (module docstring) ----------------------------------------------

    def controller_failure_report(self, rotor: int, effectiveness: float, time_s: float) -> None:
        """The fault-tolerant control's seam: rotor ``rotor`` (1..6) keeps ``effectiveness``
        (0..1; 1 restored) of its thrust from ``time_s`` (s, this state's time).

        Called once per failure learnt, at the control step that first knows it, before the
        controller steps on that state, so that the controls answering it may allow for the
        failure, which the plant applies from that very state. Replay can do the same from
        the log alone: the injection to the plant (COMMAND_LONG 420, ``confirmation`` 0) is
        logged just before the controls of that step. The fault-tolerant controllers take
        it into their memory (:func:`hexlink.controllers.report_failure`); a controller
        rebuilt later (a new plan) takes it over from there (:func:`hexlink.controllers.plan_memory`).
        """
        self.slot.report_failure(rotor, effectiveness, time_s)

    @property
    def resent_answers(self) -> int:
        """Answers sent again for re-sent states (lockstep; no second controller step)."""
        return self._answers.resent

    @property
    def reported_failures(self) -> list[FailureReport]:
        """Every rotor failure learnt, oldest first (for a controller rebuilt later, tests)."""
        return self._injections.reported

    @property
    def injections_sent(self) -> int:
        """Failure injections sent to the plant, re-sends included."""
        return self._injections.sent

    @property
    def injections_acknowledged(self) -> int:
        """The plant's COMMAND_ACKs accepting an injection."""
        return self._injections.acknowledged

    @property
    def controller(self) -> Any:
        """The controller flying now (:class:`ControllerSlot`), or None (motors off)."""
        return self.slot.controller

    @property
    def rebuilds(self) -> int:
        return self.slot.rebuilds

    @property
    def gains_changes(self) -> int:
        return self.slot.gains_changes

    def _preamble_facts(self) -> PreambleFacts:
        vehicle = self.vehicle
        return PreambleFacts(self.airframe_name, self.controller_name, self._params(),
                             getattr(vehicle, "mission", ()),  # () for a test double without one
                             tuple(getattr(vehicle, "home", (0.0, 0.0, 0.0))), self.control_period_s,
                             self.airframe.motor_time_constant_s,
                             () if self.navigation is None else tuple(preamble_tokens(self.navigation.stage).items()))

    def _params(self) -> Params | None:
        # A VehicleProtocol need not have parameters (test doubles); Vehicle always does.
        return getattr(self.vehicle, "params", None)

    # --- timers -------------------------------------------------------------------------

    def _tick(self) -> None:
        """The vehicle's 50 Hz tick, if due (companion clock, or wall time when slower)."""
        if self.clock.tick_due(self._wall_s):
            self.gcs.broadcast(self.vehicle.tick(self.now_s, gcs_s=self.gcs_s))

    def _flush(self) -> list[Send]:
        out = self._out
        if not out:
            return []
        flushed = out[:]  # the list itself is shared with the ground-station side
        out.clear()
        return flushed
