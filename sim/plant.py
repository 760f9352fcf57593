"""The MAVLink plant server: the physics on the far side of the plant link (docs/plant-link.md).

:class:`PlantServer` is sans-socket: it takes received packets and the wall time and
returns datagrams to send, so every rule below is testable without sleeping. :func:`serve`
is the thin I/O loop around it (one :class:`hexlink.link.UdpEndpoint`, the ``--drop``
fault injection, signals). The server is a facade over one module per job:

* :mod:`sim.plant_pairing`: who the companion is (the first valid source, or the one
  given), foreign sources dropped unparsed, re-pairing after ``repair_after_s`` of
  silence, the signed link's refusals.
* :mod:`sim.plant_packets`: what the plant sends (the plant outbox): ODOMETRY,
  HIL_STATE_QUATERNION, WIND_COV in wind, rotor failures' STATUSTEXT, HEARTBEAT.
* :mod:`sim.plant_injections`: COMMAND_LONG MAV_CMD_INJECT_FAILURE from the companion.
* :mod:`sim.plant_timing`: when something is due (lockstep re-sends, real time, the
  motor cut, heartbeats).
* :mod:`sim.plant_model`: the physics itself, as the in-process runner steps it.

Protocol (docs/plant-link.md)
------------------------------
* In: HIL_ACTUATOR_CONTROLS, ``controls[0..5]`` = thrust / thrust_max (0..1 planar,
  -1..1 omni), ``mode`` bit MAV_MODE_FLAG_SAFETY_ARMED (clear: motors off), ``flags`` bit 0
  lockstep, ``time_usec`` = the plant time the command answers. HEARTBEAT. COMMAND_LONG
  MAV_CMD_INJECT_FAILURE for the plant's component, one rotor each
  (:mod:`sim.plant_injections`).
* Out, to the companion only (:mod:`sim.plant_pairing`): one datagram per control period
  with ODOMETRY and HIL_STATE_QUATERNION (and WIND_COV in wind, and a STATUSTEXT per rotor
  failure that took effect), HEARTBEAT at 1 Hz (wall); what each holds is in
  :mod:`sim.plant_packets`.
* Every value travels as float32 (MAVLink); the plant's own state stays float64 and is
  never rounded, so a lockstep run differs from the in-process runner only by what the
  controller sees (float32 state, float32 thrust ratios): below a micrometre of offset on
  the seed 000 missions (``tests/test_sitl.py`` checks it exactly).
* Time (:mod:`sim.plant_timing`): the plant owns it, ``t = steps * dt`` exactly as
  ``sim/closed_loop.py`` counts it. Lockstep: the state at t, then controls stamped t, then
  one control period, re-sending the state (doubling up to 0.25 s) while unanswered; real
  time: the wall clock times ``speed``, the last valid controls held, the motors cut after
  ``cut_after_s`` without any.

Garbage, bad CRCs (counted by the endpoint), NaN or out-of-range controls (counted here)
are dropped; the last valid command stays.

Floods
------
:func:`serve` reads datagrams one by one and, before each, compares the wall clock with
:meth:`PlantServer.next_wakeup`: once a state, a re-send, a heartbeat or the motor cut is
due, it stops reading and runs :meth:`PlantServer.poll` first, so a flood on the plant port
(garbage, strangers' heartbeats, tens of thousands of datagrams a second) delays what the
plant owes by a few reads at most (16 per pass are always read, so that a plant that is
always behind still hears its companion); a datagram that made the plant send something
(controls answered with the next state) ends the pass too, so that the lockstep exchange
costs one read per state. Foreign datagrams cost a ``recvfrom`` and an
address comparison; only the companion's are parsed (and, on a signed link, verified).
While the plant may pair (no companion yet, or its companion silent past the re-pair
timeout) every source's datagrams are parsed: a new companion's first packet must count.
"""

from __future__ import annotations

import math
import random
import sys
import time
from collections.abc import Callable, Sequence
from typing import Protocol

from hexlink.airframe import Airframe
from hexlink.battery_link import PLANT_BATTERY_PERIOD_S
from hexlink.link import Address, Packet, UdpEndpoint, mavlink, resigned
from hexlink.plant_link import COMMAND_LONG_ID, CONTROLS_LAYOUT, PLANT_COMPONENT_ID
from hexlink.sensor_spec import SensorSpec
from hexlink.signing import signing_timestamp
from hexlink.state import VehicleState
from sim.battery import Battery, BatterySpec
from sim.plant_counters import PlantCounters, stats_line
from sim.plant_injections import PlantInjections
from sim.plant_model import PlantModel
from sim.plant_packets import DEFAULT_HOME, WIND_COMPONENT_ID, PlantOutbox
from sim.plant_pairing import DEFAULT_REPAIR_AFTER_S, PlantPairing
from sim.plant_timing import PlantTimers
from sim.rotors import MotorFailure
from sim.sensors import SensorSuite
from sim.wind import CALM, Wind

__all__ = [
    "DEFAULT_HOME",
    "DEFAULT_REPAIR_AFTER_S",
    "PLANT_COMPONENT_ID",
    "WIND_COMPONENT_ID",
    "PlantCounters",
    "PlantServer",
    "serve",
]

_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_HIL_ACTUATOR_CONTROLS = mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
_HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT
_CONTROLS = CONTROLS_LAYOUT  # the plant link's layout, from its one codec


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


class PlantServer:
    """The plant as a sans-socket state machine (see the module docstring for the rules).

    Parameters
    ----------
    airframe : PlanarHexParams or OmniHexParams, the plant's truth.
    lockstep : True for lockstep, False for real time at ``speed``.
    speed : real-time factor of the wall clock (ignored in lockstep), > 0.
    pace : lockstep only: at most this many times real time (:mod:`sim.plant_timing`,
        paced lockstep); None: as fast as the companion answers.
    control_period_s : time between two states (4 ms = 250 Hz).
    physics_rate_hz : RK4 rate (1 kHz); ``control_period_s`` must be a whole number of steps.
    home : (lat_deg, lon_deg, alt_amsl_m) of NED (0, 0, 0), for HIL_STATE_QUATERNION.
    resend_s : lockstep, first re-send of an unanswered state after this wall time.
    cut_after_s : real time, cut the motors after this long without valid controls.
    wind, velocity_product_terms : the planar plant's aerodynamics (:mod:`sim.aero_options`).
    motor_failures : rotor failures on a schedule (:mod:`sim.rotors`); the rotors' lag is
        the airframe's ``motor_time_constant_s``. Each failure is announced when it takes
        effect (:mod:`sim.plant_packets`).
    companion : the only address the plant pairs with, or None for the first valid peer.
    repair_after_s : wall s of companion silence after which another source may pair.
    battery : the pack drained by the rotors (:mod:`sim.battery`), reported as BATTERY_STATUS
        in the state datagram every ``PLANT_BATTERY_PERIOD_S`` of plant time; None: no battery
        (nothing sent).
    signing_key : 32-byte MAVLink 2 signing key: sign what is sent and accept only
        packets whose :attr:`hexlink.link.Packet.signed` is True (the endpoint that parses
        them must have the same key). Call :meth:`sync_signing_clock` with the Unix time.
    say : where one-line notices go (stderr).

    Use: ask :meth:`admits` about each datagram's source before parsing it (or not: handle
    asks too), feed :meth:`handle` the packets of those admitted, call :meth:`poll` at
    :meth:`next_wakeup` at the latest; both return ``(datagram, address)`` pairs to send.
    """

    def __init__(
        self,
        airframe: Airframe,
        *,
        lockstep: bool = False,
        speed: float = 1.0,
        pace: float | None = None,
        control_period_s: float = 0.004,
        physics_rate_hz: int = 1000,
        home: tuple[float, float, float] = DEFAULT_HOME,
        resend_s: float = 0.003,
        cut_after_s: float = 0.5,
        wind: Wind = CALM,
        velocity_product_terms: bool = False,
        motor_failures: Sequence[MotorFailure] = (),
        companion: Address | None = None,
        repair_after_s: float = DEFAULT_REPAIR_AFTER_S,
        signing_key: bytes | None = None,
        say: Callable[[str], None] = _stderr,
        battery: BatterySpec | None = None,
        sensors: SensorSpec | None = None,
        sensor_seed: int = 0,
        gps_outages_s: Sequence[tuple[float, float]] = (),
    ):
        ratio = round(control_period_s * physics_rate_hz)
        if ratio < 1 or abs(ratio - control_period_s * physics_rate_hz) > 1e-9:
            raise ValueError("the control period must be a whole number of physics steps")
        if not (speed > 0.0 and math.isfinite(speed)):
            raise ValueError("speed must be a positive number")
        if pace is not None and not (pace > 0.0 and math.isfinite(pace)):
            raise ValueError("pace must be a positive number")
        if not repair_after_s > 0.0:
            raise ValueError("repair_after_s must be a positive number of seconds")
        self.lockstep = lockstep
        self.speed = speed
        self.ratio = ratio
        self.dt_s = 1.0 / physics_rate_hz
        self.step_us = 1_000_000 // physics_rate_hz if 1_000_000 % physics_rate_hz == 0 else None
        # The plant model the in-process runner steps too (sim.plant_model): body, rotors,
        # failures, and sim time in whole physics steps.
        self.physics = PlantModel(airframe, physics_rate_hz, wind=wind, velocity_product_terms=velocity_product_terms,
                                  failures=motor_failures)
        self.resend_s = resend_s
        self.cut_after_s = cut_after_s
        self.say = say
        self.counters = PlantCounters()
        self.signed = signing_key is not None
        self.outbox = PlantOutbox(home=home, period_s=ratio * self.dt_s, gravity_mps2=airframe.gravity_mps2,
                                  wind=wind if wind != CALM else None, signing_key=signing_key, say=say)
        self.mav = self.outbox.mav
        self._signing = self.outbox.signing
        self.pairing = PlantPairing(self.counters, say, companion, repair_after_s)
        self.injections = PlantInjections(self.physics, self.outbox, self.pairing, self.counters, self.signed)
        self.timers = PlantTimers(lockstep=lockstep, speed=speed, ratio=ratio, dt_s=self.dt_s, resend_s=resend_s,
                                  cut_after_s=cut_after_s, counters=self.counters, pace=pace)
        # The sensors (issue 13): HIL_SENSOR and HIL_GPS in each state's datagram, sampled
        # once per control period as the in-process runner samples them (sim.sensors).
        self.sensors = (None if sensors is None else
                        SensorSuite(sensors, sensor_seed, control_rate_hz=1.0 / (ratio * self.dt_s), home=home,
                                    gps_outages_s=gps_outages_s, gravity_mps2=airframe.gravity_mps2))
        self.thrusts_n = [0.0] * 6  # the body state and sim time are the model's: x, steps
        self._last_controls_raw = b""  # signed link: the last applied controls packet
        self._state_datagram: bytes | None = None  # the last state sent (lockstep: re-sent until answered)
        self._state_time_us = -1
        self._last_controls_time_us = -1
        self.battery = None if battery is None else Battery(battery)
        self._battery_due_us = 0

    # --- time and state -----------------------------------------------------------------

    @property
    def steps(self) -> int:
        """Physics steps since t = 0 (the model's count)."""
        return self.physics.steps

    @property
    def x(self) -> list[float]:
        """The plant's body state (the model's list: changing it changes the plant)."""
        return self.physics.x

    @x.setter
    def x(self, value: Sequence[float]) -> None:
        self.physics.x = list(value)

    @property
    def time_s(self) -> float:
        return self.steps * self.dt_s

    @property
    def time_us(self) -> int:
        if self.step_us is not None:
            return self.steps * self.step_us
        return round(self.steps * self.dt_s * 1e6)

    def vehicle_state(self) -> VehicleState:
        return self.physics.vehicle_state()

    def inject(self, rotor: int, effectiveness: float) -> None:
        """Rotor ``rotor`` (1..6) keeps ``effectiveness`` (0..1; 1 restores it) from the next
        physics step; announced with the next state (:meth:`sim.plant_model.PlantModel.inject`)."""
        self.physics.inject(rotor, effectiveness)

    # --- the parts' state, by its old names ---------------------------------------------

    @property
    def peer(self) -> Address | None:
        """The companion, once paired (:class:`sim.plant_pairing.PlantPairing`)."""
        return self.pairing.peer

    @property
    def companion(self) -> Address | None:
        return self.pairing.companion

    @property
    def repair_after_s(self) -> float:
        return self.pairing.repair_after_s

    @property
    def reset_counter(self) -> int:
        """ODOMETRY's reset_counter (:class:`sim.plant_packets.PlantOutbox`)."""
        return self.outbox.reset_counter

    @reset_counter.setter
    def reset_counter(self, value: int) -> None:
        self.outbox.reset_counter = value

    @property
    def rotor_effectiveness(self) -> list[float]:
        """What each rotor keeps of its thrust, as injected by the companion."""
        return self.injections.rotor_effectiveness

    # --- input --------------------------------------------------------------------------

    def admits(self, address: Address, now: float) -> bool:
        """Whether a datagram from ``address`` at ``now`` (wall s) is worth parsing
        (:meth:`sim.plant_pairing.PlantPairing.admits`)."""
        return self.pairing.admits(address, now)

    def handle(self, packets: Sequence, address: Address, now: float) -> list[tuple[bytes, Address]]:
        """Act on the packets of one datagram from ``address`` received at ``now`` (wall s)."""
        pairing = self.pairing
        if not pairing.admits(address, now):
            return []
        out: list[tuple[bytes, Address]] = []
        for packet in packets:
            msgid = packet.msgid
            if msgid != _HIL_ACTUATOR_CONTROLS and msgid != _HEARTBEAT and msgid != COMMAND_LONG_ID:
                continue
            if self.signed and not packet.signed:
                if packet.raw == self._last_controls_raw:
                    # The companion's re-sent answer to a re-sent state that its first copy
                    # had already answered: a duplicate (its signature is a replay), stale
                    # as it is on an unsigned link.
                    self.counters.controls_stale += 1
                    continue
                if self.injections.is_recent(packet.raw):
                    continue  # the same re-sent answer's injection: taken the first time
                pairing.refuse_unsigned(address)
                continue
            pairing.heard(address, now)
            if msgid == _HIL_ACTUATOR_CONTROLS:
                applied = self.counters.controls_applied
                out += self._on_controls(_CONTROLS.unpack(packet.raw), address, now)
                if self.signed and self.counters.controls_applied != applied:
                    self._last_controls_raw = packet.raw
            elif msgid == COMMAND_LONG_ID:
                out += self.injections.on_command(packet, address)
            else:
                out += self._on_peer(address, now)
        return out

    def _on_peer(self, address: Address, now: float) -> list[tuple[bytes, Address]]:
        """A valid sender: answer it from now on; in lockstep give it the awaited state."""
        if address == self.pairing.peer:
            return []
        self.pairing.pair(address, now)
        self.timers.heartbeat_now(now)
        if self.lockstep:
            return self._send_state(now, fresh=self._state_datagram is None)
        return []

    def _on_controls(self, fields: tuple, address: Address, now: float) -> list[tuple[bytes, Address]]:
        """HIL_ACTUATOR_CONTROLS in wire order: time_usec, flags, controls[16], mode."""
        values = fields[2:8]
        lo = self.physics.control_min
        for c in values:
            if not lo <= c <= 1.0:  # also refuses NaN
                self.counters.controls_invalid += 1
                return []
        stamp = fields[0]
        if self.lockstep:
            fresh = stamp == self._state_time_us and self._state_datagram is not None
        else:
            fresh = self._last_controls_time_us < stamp <= self.time_us
        if not fresh:
            self.counters.controls_stale += 1
            return []
        self.counters.controls_applied += 1
        if address != self.pairing.peer:  # admitted, so it may pair: its controls are accepted
            self.pairing.pair(address, now)
        out: list[tuple[bytes, Address]] = []
        self._last_controls_time_us = stamp
        if self.timers.controls_heard(now):
            self.say(f"hexsim plant: controls are back at t = {self.time_s:.3f} s"
                     + ("" if self.lockstep else ": motors running"))
        if fields[18] & _ARMED:
            scale = self.physics.thrust_max_n
            self.thrusts_n = [c * scale for c in values]
        else:
            self.thrusts_n = [0.0] * 6
        if self.lockstep:
            self._advance(self.ratio)
            if self.timers.hold(now, self.steps):
                # Paced: the new state is made now (a late copy of the old answer is stale
                # from here on) and goes out at its wall time (poll).
                self._state_datagram = self._pack_state()
                self._state_time_us = self.time_us
                return out
            out = self._send_state(now, fresh=True)
        return out

    # --- timers -------------------------------------------------------------------------

    def sync_signing_clock(self, unix_time_s: float) -> None:
        """Signed link: keep the outgoing signing timestamp at least the wall clock.

        Each signed packet moves the timestamp on by one 10 us tick only, 2.5 ms per second
        at 250 Hz, so a long-running plant would fall minutes behind, and a companion
        started later takes a new stream more than a minute older than its own clock for a
        replay and refuses it (MAVLink 2 signing). Monotonic: it never goes back.
        """
        if self._signing is not None:
            self._signing.timestamp = max(self._signing.timestamp, signing_timestamp(unix_time_s))

    def poll(self, now: float) -> list[tuple[bytes, Address]]:
        """Whatever is due at ``now`` (wall s): physics (real time), re-sends, heartbeats."""
        out: list[tuple[bytes, Address]] = []
        peer = self.pairing.peer
        if peer is not None and self.timers.heartbeat_due(now):
            out.append((self.outbox.heartbeat(), peer))
        self._check_silence(now)
        if self.lockstep:
            if self.timers.release_due(now):
                out += self._send_held(now)
            elif self.timers.resend_due(now, self._state_datagram is not None):
                out += self._send_state(now, fresh=False)
        else:
            out += self._follow_wall_clock(now)
        return out

    def next_wakeup(self, now: float) -> float:
        """The wall time by which :meth:`poll` must run again."""
        return self.timers.next_wakeup(now, self.pairing.peer is not None, self._state_datagram is not None,
                                       self.steps)

    def _check_silence(self, now: float) -> None:
        if not self.timers.silence_due(now):
            return
        if self.lockstep:
            self.say(f"hexsim plant: no controls for {self.cut_after_s:g} s: sim time held at "
                     f"t = {self.time_s:.3f} s (lockstep)")
        else:
            self.counters.motor_cuts += 1
            self.thrusts_n = [0.0] * 6
            self.say(f"hexsim plant: no controls for {self.cut_after_s:g} s: motors cut at "
                     f"t = {self.time_s:.3f} s")

    def _follow_wall_clock(self, now: float) -> list[tuple[bytes, Address]]:
        target = self.timers.wall_target(now, self.steps)
        if target is None:  # the clock starts now
            return self._send_state(now, fresh=True)
        out: list[tuple[bytes, Address]] = []
        # Every control period that is due, each with its state: the companion's controllers
        # are fixed-rate and must see every period (a late burst is at most five).
        while (self.steps // self.ratio + 1) * self.ratio <= target:
            self._advance((self.steps // self.ratio + 1) * self.ratio - self.steps)
            out += self._send_state(now, fresh=True)
        return out

    # --- physics and output ---------------------------------------------------------------

    def _advance(self, steps: int) -> None:
        physics = self.physics
        physics.advance(self.thrusts_n, steps)
        battery = self.battery
        if battery is not None:
            battery.advance(physics.rotor_thrusts_n(), steps * self.dt_s)
        if not all(map(math.isfinite, physics.x)):
            self.say(f"hexsim plant: the state stopped being finite at t = {self.time_s:.3f} s; "
                     "the vehicle is put back landed at home")
            physics.reset()

    def _send_state(self, now: float, fresh: bool) -> list[tuple[bytes, Address]]:
        datagram = self._state_datagram
        new_state = fresh or datagram is None
        if datagram is None or fresh:
            datagram = self._state_datagram = self._pack_state()
            self._state_time_us = self.time_us
        elif self._signing is not None:
            # The same state, signed again: the companion refuses a copy as a replay, and
            # in lockstep it must see the re-send to answer it again.
            datagram = self._state_datagram = resigned(datagram, self._signing)
        self.timers.sent(now, new_state, self.steps)
        peer = self.pairing.peer
        if peer is None:
            return []
        self.counters.states_sent += 1
        return [(datagram, peer)]

    def _send_held(self, now: float) -> list[tuple[bytes, Address]]:
        """Paced lockstep: the state made when its controls came, now that it is due."""
        self.timers.sent(now, True)
        peer = self.pairing.peer
        if peer is None or self._state_datagram is None:
            return []
        self.counters.states_sent += 1
        return [(self._state_datagram, peer)]

    def _pack_state(self) -> bytes:
        """The datagram of the current state (:meth:`sim.plant_packets.PlantOutbox.state`), the
        sensors' HIL_SENSOR / HIL_GPS when the plant simulates them, and the battery's
        BATTERY_STATUS when it is due."""
        physics = self.physics
        state = physics.vehicle_state()
        time_us = self.time_us
        datagram = self.outbox.state(state, time_us, self.time_s, physics.failures)
        if self.sensors is not None:
            datagram += self.outbox.sensors(self.sensors.step(state, physics.specific_force_body()))
        if self.battery is not None and time_us >= self._battery_due_us:
            self._battery_due_us = time_us + round(PLANT_BATTERY_PERIOD_S * 1e6)
            datagram += self.outbox.battery_status(self.battery.reading())
        return datagram

    def stats_line(self, endpoint: UdpEndpoint | None = None) -> str:
        counts = None if endpoint is None else (endpoint.counters.bad_packets, endpoint.counters.unknown_packets)
        return stats_line(self.counters, self.time_s, counts)


_MAX_DATAGRAMS_PER_PASS = 256  # then should_stop and the signing clock get a look in
# Read even when something is already due, so that a plant that is always behind (real time
# at a speed the machine cannot follow) still hears its companion; a flood costs at most
# this many reads (a foreign one: a recvfrom and a comparison, microseconds) per pass.
_MIN_DATAGRAMS_PER_PASS = 16


class DatagramPort(Protocol):
    """What :func:`serve` uses of its endpoint: a :class:`hexlink.link.UdpEndpoint`, or a
    test's stand-in (a protocol, so that the compiled build takes either)."""

    def wait(self, timeout_s: float) -> bool: ...

    def receive_bytes_nowait(self) -> tuple[bytes, Address] | None: ...

    def parse(self, data: bytes, address: Address) -> list[Packet]: ...

    def send_bytes(self, data: bytes, address: Address) -> bool: ...


def serve(
    server: PlantServer,
    endpoint: DatagramPort,
    should_stop: Callable[[], bool],
    *,
    drop: float = 0.0,
    seed: int | None = None,
    clock: Callable[[], float] = time.monotonic,
    unix_clock: Callable[[], float] = time.time,
) -> None:
    """Run ``server`` on ``endpoint`` until ``should_stop()``; every wait has a timeout.

    ``drop``: each datagram in (from an admitted source) and out is lost with this
    probability (seeded ``seed``). ``clock``: wall s for the server; ``unix_clock``: the
    Unix time of a signed link's timestamps.

    Order (module docstring, Floods): past the first few of a pass, a datagram is read
    only while nothing is due; a foreign one is dropped on its source address
    (:meth:`PlantServer.admits`) unparsed.
    """
    rng = random.Random(seed)
    counters = server.counters
    signed = server.signed

    def send(out: list[tuple[bytes, Address]]) -> None:
        for data, address in out:
            if drop and rng.random() < drop:
                counters.dropped_out += 1
                continue
            endpoint.send_bytes(data, address)

    while not should_stop():
        if signed:
            server.sync_signing_clock(unix_clock())
        now = clock()
        due = server.next_wakeup(now)
        if due > now:
            endpoint.wait(min(due - now, 0.1))
        for k in range(_MAX_DATAGRAMS_PER_PASS):
            now = clock()
            if now >= due and k >= _MIN_DATAGRAMS_PER_PASS:
                break  # what is owed goes first; the rest of the queue waits for it
            got = endpoint.receive_bytes_nowait()
            if got is None:
                break
            data, address = got
            if not server.admits(address, now):
                continue
            if drop and rng.random() < drop:
                counters.dropped_in += 1
                continue
            packets = endpoint.parse(data, address)
            if packets:
                out = server.handle(packets, address, now)
                if out:
                    # A state (or an answer) went out: what is owed is paid, and the next
                    # pass's wait returns at once for whatever else waits. In lockstep this
                    # is every control period: a read that would only find the socket empty
                    # is saved.
                    send(out)
                    break
                due = server.next_wakeup(now)
        send(server.poll(clock()))
