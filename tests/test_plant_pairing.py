"""sim.plant: the plant link is a pairing, optionally signed, and no flood delays what the
plant owes.

The rules are tested sans-IO (packets and a fake wall clock; the serve loop on a fake port
whose every read costs fake time); the wire with real UDP on 127.0.0.1: the plant's own
serve loop in a thread (its counters at hand), or ``hexsim plant`` as a process, against
a :class:`hexlink.link.UdpEndpoint` companion set up as the companion's plant link would be
and a plain pymavlink peer.
"""

from __future__ import annotations

import collections
import hashlib
import math
import random
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest
from sitl_helpers import Process, free_udp_port, hexsim_command, wait_until

from hexlink.airframe import PlanarHexParams
from hexlink.link import MessageLayout, UdpEndpoint, mavlink
from hexlink.signing import SIGNING_EPOCH_UNIX_S, key_from_passphrase, signing_timestamp
from sim.plant import PlantServer, serve

A = ("127.0.0.1", 40001)
B = ("127.0.0.1", 40002)
PARAMS = PlanarHexParams()
HOVER = PARAMS.hover_thrust_n / PARAMS.thrust_max_n
KEY = key_from_passphrase("plant link under test")
_CONTROLS = MessageLayout(mavlink.MAVLink_hil_actuator_controls_message)
_ODOMETRY = MessageLayout(mavlink.MAVLink_odometry_message)
_ODOMETRY_ID = mavlink.MAVLINK_MSG_ID_ODOMETRY


def _mav(key: bytes | None = None, unix_time_s: float | None = None) -> mavlink.MAVLink:
    """Plain pymavlink, signing set up by hand when given a key (not through hexlink).

    Signing timestamps follow the real clock (now, unless ``unix_time_s`` says otherwise):
    an endpoint with a key refuses a new stream more than a minute older than its own clock
    (MAVLink 2 signing), so a time taken at import would go stale in a long test run.
    """
    if unix_time_s is None:
        unix_time_s = time.time()
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.timestamp = int((unix_time_s - SIGNING_EPOCH_UNIX_S) * 100_000)
    return mav


def _controls_bytes(mav: mavlink.MAVLink, time_us: int, values, armed: bool = True) -> bytes:
    c = list(values) + [0.0] * (16 - len(values))
    return mav.hil_actuator_controls_encode(time_us, c, 128 if armed else 0, 1).pack(mav)


class _Wire:
    """Packs what companions send (signed with ``tx_key``) and parses it as the plant's
    endpoint would (``rx_key``: the plant's key)."""

    def __init__(self, tx_key: bytes | None = None, rx_key: bytes | None = None):
        self.rx = UdpEndpoint(signing_key=rx_key, decode_ids=())  # parse only
        self.mav = _mav(tx_key)

    def heartbeat(self):
        return self.rx.parse(self.mav.heartbeat_encode(13, 12, 0, 0, 0).pack(self.mav), A)

    def controls(self, time_us: int, values, armed: bool = True):
        return self.rx.parse(_controls_bytes(self.mav, time_us, values, armed), A)

    def close(self) -> None:
        self.rx.close()


@pytest.fixture
def wire():
    w = _Wire()
    yield w
    w.close()


def _states(out) -> list[tuple[tuple[str, int], int]]:
    """(address, time_usec) of every ODOMETRY in the plant's output."""
    found = []
    with UdpEndpoint(decode_ids=()) as reader:
        for data, address in out:
            found += [(address, _ODOMETRY.unpack(p.raw)[0]) for p in reader.parse(data, address)
                      if p.msgid == _ODOMETRY_ID]
    return found



def _notes(server: PlantServer) -> list[str]:
    """What ``server`` said: the list whose ``append`` it was given as ``say`` (read through
    the method, not an attribute set on the server: the compiled build's server has none
    to spare)."""
    return server.say.__self__  # type: ignore[attr-defined]

def _plant(**kw) -> PlantServer:
    notes: list[str] = []
    plant = PlantServer(PARAMS, say=notes.append, **kw)
    return plant


# --- the rules, sans-IO ------------------------------------------------------------------------


def test_the_first_valid_heartbeat_pairs_and_a_stranger_gets_nothing_and_changes_nothing(wire):
    plant = _plant(lockstep=True)
    assert _states(plant.handle(wire.heartbeat(), A, 0.0)) == [(A, 0)]
    assert plant.peer == A and plant.counters.pairings == 1
    # B's heartbeats and its controls stamped with the awaited time: nothing moves.
    for k in range(3):
        assert plant.handle(wire.heartbeat(), B, 0.1 * k) == []
    assert plant.handle(wire.controls(0, [1.0] * 6), B, 0.4) == []
    assert not plant.admits(B, 0.5)
    assert plant.steps == 0 and plant.thrusts_n == [0.0] * 6 and plant.peer == A
    assert plant.counters.foreign_datagrams == 5 and plant.counters.controls_applied == 0
    assert _notes(plant) == [("hexsim plant: ignoring 127.0.0.1:40002: not the plant's companion 127.0.0.1:40001 "
                            "(its datagrams are counted and dropped)")]  # said once
    assert {address for address, _ in _states(plant.poll(0.5))} == {A}  # the re-send too
    assert _states(plant.handle(wire.controls(0, [HOVER] * 6), A, 0.6)) == [(A, 4000)]
    assert "5 foreign datagrams" in plant.stats_line() and "1 pairings" in plant.stats_line()


def test_in_real_time_accepted_controls_pair_and_refused_ones_do_not(wire):
    plant = _plant(speed=1.0)
    for k in range(101):
        plant.poll(k / 1000.0)
    now = plant.time_us
    # Invalid (NaN) and not-yet-reached stamps pair nobody.
    assert plant.handle(wire.controls(now, [math.nan] * 6), B, 0.1) == []
    assert plant.handle(wire.controls(now + 4000, [0.5] * 6), B, 0.1) == []
    assert plant.peer is None and plant.counters.pairings == 0
    plant.handle(wire.controls(now, [0.5] * 6), A, 0.1)
    assert plant.peer == A and plant.thrusts_n == [12.5] * 6
    plant.handle(wire.controls(now, [1.0] * 6), B, 0.1)  # fresh for the plant, but foreign
    plant.handle(wire.heartbeat(), B, 0.1)
    assert plant.thrusts_n == [12.5] * 6 and plant.peer == A and plant.counters.foreign_datagrams == 2
    out = []
    for k in range(101, 201):
        out += plant.poll(k / 1000.0)
    assert {address for address, _ in _states(out)} == {A}


@pytest.mark.parametrize("lockstep", [False, True], ids=["real-time", "lockstep"])
def test_re_pairing_only_after_the_companion_was_silent_for_the_timeout(wire, lockstep):
    plant = _plant(lockstep=lockstep, speed=1.0)
    assert plant.repair_after_s == 3.0
    plant.poll(0.0)
    plant.handle(wire.heartbeat(), A, 0.0)
    plant.handle(wire.controls(0, [HOVER] * 6), A, 0.5)
    plant.handle(wire.heartbeat(), A, 1.0)  # A's last word
    assert plant.handle(wire.heartbeat(), B, 3.999) == [] and plant.counters.foreign_datagrams == 1
    assert plant.peer == A
    out = plant.handle(wire.heartbeat(), B, 4.0)
    assert plant.peer == B and plant.counters.pairings == 2
    assert _notes(plant)[-1] == ("hexsim plant: companion 127.0.0.1:40001 silent for 3.0 s: "
                               "paired with 127.0.0.1:40002 instead")
    if lockstep:  # the new companion gets the awaited state at once, and time goes on
        assert _states(out) == [(B, 4000)]
        assert _states(plant.handle(wire.controls(4000, [HOVER] * 6), B, 4.001)) == [(B, 8000)]
    out = plant.poll(5.0) + plant.poll(5.004)
    assert out and {address for _, address in out} == {B}
    # The old companion is a stranger now, even with valid controls.
    assert plant.handle(wire.controls(plant.time_us, [1.0] * 6), A, 5.01) == []
    assert plant.counters.foreign_datagrams == 2 and plant.thrusts_n != [25.0] * 6


def test_a_fixed_companion_is_the_only_peer_ever(wire):
    plant = _plant(lockstep=True, companion=A)
    assert plant.handle(wire.heartbeat(), B, 0.0) == [] and plant.peer is None
    assert _states(plant.handle(wire.heartbeat(), A, 1.0)) == [(A, 0)]
    # A silent for a minute and more: still nobody else.
    assert plant.handle(wire.heartbeat(), B, 100.0) == [] and plant.peer == A
    assert plant.counters.foreign_datagrams == 2 and plant.counters.pairings == 1
    assert _states(plant.handle(wire.controls(0, [HOVER] * 6), A, 101.0)) == [(A, 4000)]


def test_a_signed_plant_takes_only_valid_fresh_signatures():
    signed, unsigned, forged = _Wire(KEY, KEY), _Wire(None, KEY), _Wire(bytes(32), KEY)
    for w in (unsigned, forged):  # one parser, as the plant has one endpoint
        w.close()
        w.rx = signed.rx
    plant = _plant(lockstep=True, signing_key=KEY)
    now = time.time()
    plant.sync_signing_clock(now)
    for w in (unsigned, forged):
        assert plant.handle(w.heartbeat(), A, 0.0) == []
    assert plant.peer is None and plant.counters.unsigned_refused == 2
    hello = signed.mav.heartbeat_encode(13, 12, 0, 0, 0).pack(signed.mav)
    out = plant.handle(signed.rx.parse(hello, A), A, 0.1)
    assert _states(out) == [(A, 0)]
    # What the plant sends is signed, with a timestamp that follows the wall clock.
    checker = _mav(KEY)
    [odometry, hil] = checker.parse_buffer(out[0][0])
    assert odometry._signed and hil._signed
    assert signing_timestamp(now) <= plant.mav.signing.timestamp
    # A replay of a good packet, unsigned controls: refused; signed controls: a step.
    assert plant.handle(signed.rx.parse(hello, A), A, 0.2) == []
    assert plant.handle(unsigned.controls(0, [1.0] * 6), A, 0.3) == [] and plant.steps == 0
    assert plant.counters.unsigned_refused == 4
    assert _states(plant.handle(signed.controls(0, [HOVER] * 6), A, 0.4)) == [(A, 4000)]
    # A signed packet from another source is foreign, not "unsigned".
    assert plant.handle(signed.heartbeat(), B, 0.5) == []
    assert plant.counters.foreign_datagrams == 1 and plant.counters.unsigned_refused == 4
    assert len(_notes(plant)) == 2
    assert _notes(plant)[0] == ("hexsim plant: refusing packets from 127.0.0.1:40001 without a valid signature: "
                              "the plant link is signed (counted and dropped)")
    signed.close()


# --- the serve loop under a flood, on a fake port and clock ------------------------------------


class _FloodedPort:
    """What :func:`serve` reads and writes, in fake wall time: an endless flood of strangers'
    datagrams (one every ``flood_every_s``), and a companion at A that answers each state
    ``latency_s`` later with hover controls, until ``answer_until_s``. Every read costs
    ``read_s`` of fake time and every parse ``parse_s`` (a Python frame search)."""

    def __init__(self, *, flood_every_s=10e-6, read_s=2e-6, parse_s=30e-6, latency_s=100e-6, answer_until_s=math.inf):
        self.t = 0.0
        self.flood_every_s, self.read_s, self.parse_s = flood_every_s, read_s, parse_s
        self.latency_s, self.answer_until_s = latency_s, answer_until_s
        self.rx = UdpEndpoint(decode_ids=())
        self.mav = _mav()
        stranger = _mav()
        self.flood = [bytes(random.Random(3).randrange(256) for _ in range(200)),
                      stranger.heartbeat_encode(13, 12, 0, 0, 0).pack(stranger)]
        self.next_flood = 0.0
        self.flood_read = 0
        self.companion = collections.deque([(0.0, self.mav.heartbeat_encode(13, 12, 0, 0, 0).pack(self.mav))])
        self.states: list[tuple[float, int]] = []  # (fake wall s sent, time_usec)
        self.last_controls_read = -math.inf

    def wait(self, timeout_s: float) -> bool:
        arrival = min(self.next_flood, self.companion[0][0] if self.companion else math.inf)
        if arrival > self.t + timeout_s:
            self.t += timeout_s
            return False
        self.t = max(self.t, arrival)
        return True

    def receive_bytes_nowait(self):
        self.t += self.read_s
        if self.companion and self.companion[0][0] <= min(self.t, self.next_flood):
            return self.companion.popleft()[1], A
        if self.next_flood <= self.t:
            self.next_flood += self.flood_every_s
            self.flood_read += 1
            return self.flood[self.flood_read % 2], B
        return None

    def parse(self, data: bytes, address):
        self.t += self.parse_s
        if address == A and len(data) > 30:
            self.last_controls_read = self.t
        return self.rx.parse(data, address)

    def send_bytes(self, data: bytes, address) -> bool:
        assert address == A
        for packet in self.rx.parse(data, address):
            if packet.msgid == _ODOMETRY_ID:
                time_us = _ODOMETRY.unpack(packet.raw)[0]
                self.states.append((self.t, time_us))
                if self.t < self.answer_until_s:
                    self.companion.append((self.t + self.latency_s, _controls_bytes(self.mav, time_us, [HOVER] * 6)))
        return True


def test_an_endless_flood_delays_no_state_and_not_the_motor_cut():
    """100,000 strangers' datagrams a second (five times the attack), each read costing 2 us
    and each parse 30 us: every state still leaves within 0.1 ms of its time, and the
    motors are cut 0.5 s after the last controls, within 0.1 ms."""
    port = _FloodedPort(answer_until_s=0.3)
    notes: list[tuple[float, str]] = []
    plant = PlantServer(PARAMS, speed=1.0, say=lambda line: notes.append((port.t, line)))
    serve(plant, port, lambda: port.t > 1.0, clock=lambda: port.t)
    port.rx.close()
    times = [time_us for _, time_us in port.states]
    assert times == list(range(0, 4000 * len(times), 4000)) and len(times) >= 240
    assert plant.counters.lag_skips == 0 and plant.counters.foreign_datagrams == port.flood_read > 90_000
    first_s = port.states[0][0]  # the plant's clock starts with the first state
    lateness = [sent - (first_s + time_us * 1e-6) for sent, time_us in port.states]
    assert -1e-9 <= min(lateness) and max(lateness) <= 1e-4
    [cut_s] = [t for t, line in notes if "motors cut" in line]
    assert plant.counters.motor_cuts == 1
    assert abs(cut_s - port.last_controls_read - 0.5) <= 1e-4


# --- the wire: the serve loop in a thread on a real port ----------------------------------------


class _ServedPlant:
    """:func:`serve` on a real 127.0.0.1 port in a thread, as ``hexsim plant`` runs it."""

    def __init__(self, key: bytes | None = None, **kw):
        self.notes: list[str] = []
        self.server = PlantServer(PARAMS, say=self.notes.append, signing_key=key, **kw)
        self.endpoint = UdpEndpoint(("127.0.0.1", 0), src_component=self.server.mav.srcComponent, decode_ids=(),
                                    signing_key=key)
        self.address = self.endpoint.address
        self.counters = self.server.counters
        self._stop = threading.Event()
        self._thread = threading.Thread(target=serve, args=(self.server, self.endpoint, self._stop.is_set),
                                        daemon=True)

    def __enter__(self) -> _ServedPlant:  # noqa: PYI034 - typing.Self is 3.11+
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(10.0)
        assert not self._thread.is_alive()

    def __exit__(self, *exc) -> None:
        self.stop()
        self.endpoint.close()


def _companion_link(key: bytes | None = None) -> UdpEndpoint:
    """The companion's plant link as the lead wires it: with a key, only signed packets in."""
    return UdpEndpoint(("127.0.0.1", 0), decode_ids=(mavlink.MAVLINK_MSG_ID_STATUSTEXT,), signing_key=key,
                       accept_unsigned=None if key is None else (lambda msgid: False))


def _say_hello(link: UdpEndpoint, to) -> None:
    link.send(link.mav.heartbeat_encode(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID,
                                        0, 0, 0), to)


def _next_odometry(link: UdpEndpoint, after_us: int = -1, timeout_s: float = 10.0):
    """The fields of the next ODOMETRY on ``link`` stamped after ``after_us`` (lockstep
    re-sends the last one until answered), and whether it was signed."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        got = link.receive(0.1)
        for packet in got[0] if got else ():
            if packet.msgid == _ODOMETRY_ID:
                fields = _ODOMETRY.unpack(packet.raw)
                if fields[0] > after_us:
                    return fields, packet.signed
    raise AssertionError(f"no state after {after_us} us within {timeout_s:g} s")


class _HoverCompanion(threading.Thread):
    """Answers every state with hover thrust (armed) and says HEARTBEAT every second."""

    def __init__(self, plant_address):
        super().__init__(daemon=True)
        self.link = _companion_link()
        self.plant_address = plant_address
        self.states: list[tuple] = []
        self.stop_event = threading.Event()

    def run(self) -> None:
        next_hello = 0.0
        while not self.stop_event.is_set():
            if time.monotonic() >= next_hello:
                next_hello = time.monotonic() + 1.0
                _say_hello(self.link, self.plant_address)
            got = self.link.receive(0.05)
            for packet in got[0] if got else ():
                if packet.msgid == _ODOMETRY_ID:
                    fields = _ODOMETRY.unpack(packet.raw)
                    self.states.append(fields)
                    controls = [HOVER] * 6 + [0.0] * 10
                    self.link.send_bytes(self.link.pack_fast(_CONTROLS, fields[0], 1, *controls, 128),
                                         self.plant_address)

    def close(self) -> None:
        self.stop_event.set()
        self.join(5.0)
        self.link.close()


def test_a_strangers_heartbeats_and_controls_during_a_hover_divert_no_state():
    """The attack as found: a stranger's HEARTBEAT every 0.4 s (and full-thrust controls)
    during a 10 m hover in real time."""
    served = _ServedPlant(speed=1.0)
    served.server.x[4] = -10.0  # 10 m up, at rest, on hover thrust from the start
    served.server.thrusts_n = [HOVER * PARAMS.thrust_max_n] * 6
    # ... its rotors already at hover speed (sim/rotors.py: they lag behind their command).
    served.server.physics.rotor_speeds_radps = [math.sqrt(PARAMS.hover_thrust_n / PARAMS.thrust_coeff_n_per_radps2)] * 6
    with served as plant:
        companion = _HoverCompanion(plant.address)
        companion.start()
        stranger = UdpEndpoint(("127.0.0.1", 0))
        try:
            wait_until(lambda: len(companion.states) >= 25, 20.0, "the companion hovering")
            sent = 0
            pace = threading.Event()
            deadline = time.monotonic() + 30.0
            while plant.counters.foreign_datagrams < 12:
                assert time.monotonic() < deadline, "the plant did not count the stranger's datagrams"
                _say_hello(stranger, plant.address)
                stamp = companion.states[-1][0] + 1
                stranger.send_bytes(stranger.pack_fast(_CONTROLS, stamp, 1, *([1.0] * 16), 128), plant.address)
                sent += 2
                pace.wait(0.4)  # the attacker's pace, not a wait for a result
            wait_until(lambda: plant.counters.foreign_datagrams == sent, 10.0, "every stranger datagram counted")
            plant.stop()
            states_sent = plant.counters.states_sent
            wait_until(lambda: len(companion.states) == states_sent, 10.0, "every state at the companion")
        finally:
            companion.close()
        assert stranger.receive_bytes_nowait() is None  # nothing ever went to the stranger
        stranger.close()
    times = [s[0] for s in companion.states]  # from the first state after pairing on, every one
    assert times == list(range(times[0], times[0] + 4000 * len(times), 4000))
    assert plant.counters.motor_cuts == 0 and plant.counters.pairings == 1
    # Hover thrust all along: no motor cut, no full-thrust pulse (either would show here).
    assert all(abs(s[10]) < 1e-3 and abs(s[3] + 10.0) < 1e-3 for s in companion.states)
    assert [n for n in plant.notes if "ignoring" in n] == [
        (f"hexsim plant: ignoring 127.0.0.1:{stranger.address[1]}: not the plant's companion "
         f"127.0.0.1:{companion.link.address[1]} (its datagrams are counted and dropped)")]


def test_over_the_wire_a_restarted_companion_takes_over_after_the_silence():
    with _ServedPlant(speed=1.0, repair_after_s=0.5) as plant:
        old, new = _companion_link(), _companion_link()
        _say_hello(old, plant.address)
        _next_odometry(old)

        def stranger_refused() -> bool:  # while the old one talks, the new one is a stranger
            _say_hello(old, plant.address)
            _say_hello(new, plant.address)
            return plant.counters.foreign_datagrams >= 3

        wait_until(stranger_refused, 10.0, "the new companion refused", poll_s=0.05)
        assert plant.server.peer == old.address
        old.close()  # the old companion is gone

        def taken_over() -> bool:
            _say_hello(new, plant.address)
            got = new.receive(0.1)
            return bool(got and any(p.msgid == _ODOMETRY_ID for p in got[0]))

        wait_until(taken_over, 10.0, "a state at the new companion")
        assert plant.server.peer == new.address and plant.counters.pairings == 2
        assert any(f"paired with 127.0.0.1:{new.address[1]} instead" in n for n in plant.notes)
        new.close()


def test_over_the_wire_a_signed_plant_refuses_unsigned_controls_and_takes_signed_ones():
    with _ServedPlant(KEY, lockstep=True) as plant:
        link = _companion_link(KEY)
        plain = _mav()
        link.send_bytes(plain.heartbeat_encode(13, 12, 0, 0, 0).pack(plain), plant.address)
        wait_until(lambda: plant.counters.unsigned_refused == 1, 10.0, "the unsigned heartbeat refused")
        assert plant.server.peer is None
        _say_hello(link, plant.address)
        first, signed = _next_odometry(link)
        assert first[0] == 0 and signed
        # Unanswered, it comes again, signed afresh: a byte copy would be refused as a
        # replay, and a lockstep companion that lost its answer would never hear it.
        again, signed = _next_odometry(link)
        assert again[0] == 0 and signed and plant.counters.resends >= 1
        # Unsigned full thrust from the companion's own socket: refused, time does not move.
        link.send_bytes(_controls_bytes(plain, 0, [1.0] * 6), plant.address)
        wait_until(lambda: plant.counters.unsigned_refused == 2, 10.0, "the unsigned controls refused")
        # Signed zero thrust (armed), through pack_fast as the companion sends its answers.
        answer = link.pack_fast(_CONTROLS, 0, 1, *([0.0] * 16), 128)
        link.send_bytes(answer, plant.address)
        second, signed = _next_odometry(link, after_us=0)
        assert second[0] == 4000 and signed
        assert second[3] == 0.0 and second[10] == 0.0  # still on the ground: no full-thrust step
        assert plant.counters.controls_applied == 1 and plant.counters.controls_stale == 0
        # The same answer again (the companion's reply to a re-sent state): a duplicate.
        link.send_bytes(answer, plant.address)
        wait_until(lambda: plant.counters.controls_stale == 1, 10.0, "the duplicate answer counted stale")
        assert plant.counters.unsigned_refused == 2 and plant.counters.controls_applied == 1
        link.close()


# --- hexsim plant, a real process ---------------------------------------------------------------


def _start(*argv: str) -> tuple[Process, tuple[str, int]]:
    port = free_udp_port()
    plant = Process(hexsim_command("plant", "--port", str(port), *argv))
    try:
        plant.wait_line(r"listening on", 20.0)
    except AssertionError:
        plant.stop()
        raise
    return plant, ("127.0.0.1", port)


def _stats(plant: Process) -> dict[str, int]:
    plant.signal(signal.SIGTERM)
    assert plant.wait(10.0) == 0
    line = plant.wait_line(r"stats:", 5.0)
    figures = {}
    for part in line.split("stats: ", 1)[1].split(", "):
        number, _, name = part.partition(" ")
        if number.isdigit():
            figures[name] = int(number)
    return figures


def test_hexsim_plant_with_companion_pairs_with_that_address_only():
    link = _companion_link()
    stranger = UdpEndpoint(("127.0.0.1", 0))
    plant, address = _start("--lockstep", "--companion", f"127.0.0.1:{link.address[1]}")
    with plant:
        assert f"companion 127.0.0.1:{link.address[1]} only" in plant.stdout[0]
        _say_hello(stranger, address)
        plant.wait_line(rf"ignoring 127\.0\.0\.1:{stranger.address[1]}: not the plant's companion", 10.0)
        _say_hello(link, address)
        assert _next_odometry(link)[0][0] == 0
        assert stranger.receive_bytes_nowait() is None
        stats = _stats(plant)
    assert stats["foreign datagrams"] == 1 and stats["pairings"] == 1
    link.close()
    stranger.close()


def test_hexsim_plant_signing_key_interoperates_with_a_plain_pymavlink_peer(tmp_path):
    key_file = tmp_path / "plant.key"
    key_file.write_text("a passphrase for the plant link\n")
    key = hashlib.sha256(b"a passphrase for the plant link").digest()  # MAVProxy's rule, by hand
    plant, address = _start("--lockstep", "--signing-key", str(key_file))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(10.0)
    with plant, sock:
        assert "signed link" in plant.stdout[0]
        signed, plain = _mav(key, time.time()), _mav()
        parser = _mav(key, time.time())

        def state_after(data: bytes, after_us: int = -1):
            """Send ``data``, return the next ODOMETRY stamped after ``after_us`` (the
            socket's timeout is the deadline)."""
            sock.sendto(data, address)
            while True:
                for msg in parser.parse_buffer(sock.recvfrom(65535)[0]) or []:
                    if msg.get_type() == "ODOMETRY" and msg.time_usec > after_us:
                        return msg

        sock.sendto(_controls_bytes(plain, 0, [1.0] * 6), address)  # unsigned: refused
        plant.wait_line(r"refusing packets from 127\.0\.0\.1:\d+ without a valid signature", 10.0)
        first = state_after(signed.heartbeat_encode(13, 12, 0, 0, 0).pack(signed))
        assert first.time_usec == 0 and first._signed
        second = state_after(_controls_bytes(signed, 0, [0.0] * 6), after_us=0)
        assert second.time_usec == 4000 and second._signed and second.vz == 0.0
        stats = _stats(plant)
    assert stats["unsigned refused"] == 1 and stats["controls applied"] == 1 and stats["pairings"] == 1


def _lockstep_flight(states: int, flood: int = 0) -> tuple[list[tuple], dict[str, int]]:
    """A lockstep flight of a little altitude loop (climb to 2 m) against ``hexsim plant``,
    ``states`` states long (at least, with a flood: until all ``flood`` datagrams are out),
    while another socket floods the plant's port with garbage and strangers' packets."""
    plant, address = _start("--lockstep")
    link = _companion_link()
    flooder = threading.Thread()
    done = threading.Event()
    record: list[tuple] = []

    def spray() -> None:
        rng = random.Random(7)
        mav = _mav()
        with UdpEndpoint(("127.0.0.1", 0)) as sock:
            hello = mav.heartbeat_encode(13, 12, 0, 0, 0).pack(mav)
            pace = threading.Event()
            for k in range(flood):
                kind = k % 4
                if kind == 0:
                    data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
                elif kind == 1:
                    data = hello
                else:  # controls stamped with the awaited time: taken, they would change the flight
                    stamp = record[-1][0] if record else 0
                    data = _controls_bytes(mav, stamp, [rng.random() for _ in range(6)])
                sock.send_bytes(data, address)
                if k % 200 == 199:
                    pace.wait(0.01)  # about 20,000 a second
        done.set()

    with plant:
        _say_hello(link, address)
        answer = b""
        answered = -1
        deadline = time.monotonic() + 120.0
        while len(record) < states or (flood and not done.is_set()):
            assert time.monotonic() < deadline, "the lockstep flight did not finish"
            got = link.receive(0.5)
            for packet in got[0] if got else ():
                if packet.msgid != _ODOMETRY_ID:
                    continue
                f = _ODOMETRY.unpack(packet.raw)
                if f[0] != answered:
                    record.append((f[0], f[1], f[2], f[3], f[8], f[9], f[10]))
                    answered = f[0]
                    u = min(1.0, max(0.0, HOVER * (1.0 + 0.4 * (f[3] + 2.0) + 0.6 * f[10])))
                    answer = link.pack_fast(_CONTROLS, f[0], 1, *([u] * 6), *([0.0] * 10), 128)
                    if flood and not flooder.is_alive() and not done.is_set() and len(record) == 10:
                        flooder = threading.Thread(target=spray, daemon=True)
                        flooder.start()
                link.send_bytes(answer, address)  # a re-sent state gets the same answer again
        # The last answer is on its way: the plant has applied it once it sends the next state,
        # and only then do its counters hold every answer (read earlier, they may miss it).
        while True:
            assert time.monotonic() < deadline, "the plant did not take the last answer"
            got = link.receive(0.5)
            if got and any(p.msgid == _ODOMETRY_ID and _ODOMETRY.unpack(p.raw)[0] != answered for p in got[0]):
                break
            link.send_bytes(answer, address)
        flooder.join(30.0) if flooder.is_alive() else None
        stats = _stats(plant)
    link.close()
    return record, stats


def test_a_flood_on_the_plant_port_leaves_a_lockstep_flight_identical():
    flooded, stats = _lockstep_flight(300, flood=20_000)
    clean, clean_stats = _lockstep_flight(len(flooded))
    assert len(flooded) >= 300 and flooded[-1][3] < flooded[0][3] - 0.1  # it climbed
    assert flooded == clean
    assert stats["foreign datagrams"] > 1000 and clean_stats["foreign datagrams"] == 0
    assert stats["controls applied"] == clean_stats["controls applied"] and stats["pairings"] == 1


def test_hexsim_plant_help_explains_the_companion_link():
    done = subprocess.run(hexsim_command("plant", "--help"), capture_output=True, text=True, timeout=60,
                          check=False)
    assert done.returncode == 0
    text = " ".join(done.stdout.split())
    for needle in ("--companion HOST:PORT", "--signing-key FILE", "silent for 3 s of wall time",
                   "never with anyone else", "packets without a valid signature are counted and ignored"):
        assert needle in text


@pytest.mark.parametrize(("argv", "sentence"), [
    (("--companion", "nonsense"),
     "hexsim: error: --companion 'nonsense' is not HOST:PORT with a port 1-65535 (such as 127.0.0.1:14540)"),
    (("--companion", "127.0.0.1:0"),
     "hexsim: error: --companion '127.0.0.1:0' is not HOST:PORT with a port 1-65535 (such as 127.0.0.1:14540)"),
    (("--signing-key", "/nonexistent/plant.key"),
     "hexsim: error: cannot read signing key file /nonexistent/plant.key (No such file or directory)"),
])
def test_hexsim_plant_bad_link_options_are_one_sentence(argv, sentence):
    with Process(hexsim_command("plant", "--port", "0", *argv)) as plant:
        assert plant.wait(20.0) == 2
        assert plant.stderr == [sentence]


def test_a_sitl_pair_with_a_signed_plant_link_flies_as_an_unsigned_one(tmp_path):
    """hexlink sitl --plant-signing-key: both processes sign the plant link (the plant pairs
    with the launcher's own socket only); the flight is the unsigned flight, to the bit."""
    from hexlink.mission.files import load_mission
    from sim.sitl import SitlOptions, fly_sitl

    key_file = tmp_path / "plant.key"
    key_file.write_text("plant link passphrase\n")
    mission = load_mission(Path(__file__).resolve().parents[1] / "missions" / "seed000_test1.plan")
    runs = [fly_sitl(mission, PlanarHexParams(), "planar-hex", "path",
                     SitlOptions(lockstep=True, gcs_port=free_udp_port(), plant_signing_key_file=key))
            for key in (str(key_file), None)]
    signed, plain = (run.result for run in runs)
    assert signed.status.value == plain.status.value == "completed"
    assert signed.trace.thrusts_n == plain.trace.thrusts_n
    assert runs[0].link["plant_link_bad_packets"] == 0
