"""MAV_CMD_INJECT_FAILURE from a ground station through the vehicle and the companion to the
plant, and the failures in the log and the report.

* The vehicle, over real UDP (a vehicle behind a socket, a pymavlink peer): motors OFF,
  SLOW and OK (restore), one rotor or all (instance 0), ACCEPTED with a STATUSTEXT and one
  event per rotor; another unit or type UNSUPPORTED, another instance DENIED, SYS_FAILURE_EN
  0 DENIED, each with its sentence; a retry is not executed twice.
* The plant, sans-IO: it takes an injection from its companion only (and on a signed link
  only signed), answers with a COMMAND_ACK, applies it from the state the datagram answers,
  announces it once, and the physics follows rotor 6's loss.
* The companion and the plant joined without sockets (as the golden logs are made): the
  failure is reported to the controller's seam at the step whose answer carries it, the
  same step gives the same flight on every run, lost packets change nothing, and the log
  still replays.
* The SITL pair in lockstep with a pymavlink ground station: ``failure motor off -i 6`` in
  a hover, the vehicle yaws the way rotor 6's loss predicts, the log holds the command and
  the plant's announcement, and ``hexlink report`` lists the failure.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import threading
import time

import pytest
from sitl_helpers import free_udp_port, hexlink_command, wait_until
from udp_vehicle_server import UdpVehicleServer

from hexlink.airframe import PlanarHexParams, load_airframe
from hexlink.companion.core import CompanionCore, FailureReport, Link
from hexlink.failures import parse_rotor_announcement, rotor_announcement
from hexlink.link import MessageLayout, UdpEndpoint
from hexlink.params import Params
from hexlink.plant_link import (
    COMMAND_LONG_LAYOUT,
    PLANT_COMPONENT_ID,
    MotorInjection,
    pack_motor_injection,
    read_motor_injection,
)
from hexlink.replay import replay
from hexlink.report import make_report
from hexlink.signing import key_from_passphrase, setup_signing
from hexlink.tlog import TlogWriter, read_tlog
from hexlink.vehicle import FailureInjected, Vehicle
from hexlink.vehicle.modes import Mode, custom_mode_of
from hexlink.wire import Packet, split_frames
from sim.failure_watch import tilt_rad
from sim.plant import PlantServer
from sim.sitl import SitlOptions, serve_sitl

os.environ.setdefault("MAVLINK20", "1")  # before mavutil is imported: it reads it then
from pymavlink import mavutil

mavutil.set_dialect("common")
m = mavutil.mavlink

INJECT = m.MAV_CMD_INJECT_FAILURE
MOTOR = m.FAILURE_UNIT_SYSTEM_MOTOR
OK, OFF, SLOW, STUCK = m.FAILURE_TYPE_OK, m.FAILURE_TYPE_OFF, m.FAILURE_TYPE_SLOW, m.FAILURE_TYPE_STUCK
ACCEPTED, DENIED, UNSUPPORTED = m.MAV_RESULT_ACCEPTED, m.MAV_RESULT_DENIED, m.MAV_RESULT_UNSUPPORTED
PARAMS = PlanarHexParams()
HOVER = PARAMS.hover_thrust_n / PARAMS.thrust_max_n
COMPANION = ("127.0.0.1", 40001)
STRANGER = ("127.0.0.1", 40002)


# --- a pymavlink ground station ------------------------------------------------------------


class Gcs:
    """A plain pymavlink ground station (``mavutil`` ``udpout``, 255/190) sending to ``port``."""

    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                               source_component=190, dialect="common")
        self.texts: list[str] = []
        self.seen: list = []
        self._next_heartbeat = 0.0

    def close(self) -> None:
        self.conn.close()

    def send_command(self, command: int, *params: float, confirmation: int = 0) -> None:
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(1, 1, command, confirmation, *p)

    def receive(self, predicate, timeout_s: float, what: str):
        """The first message from now on for which ``predicate`` holds (a HEARTBEAT every
        0.5 s meanwhile, so that the vehicle knows where to send); every message read is kept
        in ``seen``, in order, and STATUSTEXTs' texts in ``texts``."""
        found: list = []

        def one() -> bool:
            if time.monotonic() >= self._next_heartbeat:
                self._next_heartbeat = time.monotonic() + 0.5
                self.conn.mav.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            msg = self.conn.recv_match(blocking=True, timeout=0.5)
            while msg is not None:
                self.seen.append(msg)
                if msg.get_type() == "STATUSTEXT":
                    self.texts.append(msg.text)
                if predicate(msg):
                    found.append(msg)
                    return True
                msg = self.conn.recv_match(blocking=False)
            return False

        wait_until(one, timeout_s, what, poll_s=0.0)
        return found[0]

    def command(self, command: int, *params: float, confirmation: int = 0) -> int:
        """Send and return the ACK's result."""
        self.send_command(command, *params, confirmation=confirmation)
        return self.receive(lambda msg: msg.get_type() == "COMMAND_ACK" and msg.command == command, 5.0,
                            f"COMMAND_ACK of command {command}").result

    def said_after_ack(self, command: int, timeout_s: float = 5.0) -> str:
        """The first sentence (STATUSTEXT, chunks joined) after the last COMMAND_ACK of
        ``command`` read: the vehicle sends the ACK first, then the sentence."""
        ack = max(i for i, msg in enumerate(self.seen)
                  if msg.get_type() == "COMMAND_ACK" and msg.command == command)

        def sentence() -> str | None:
            found = _sentences(self.seen[ack + 1:])
            return found[0] if found else None

        if sentence() is None:
            self.receive(lambda msg: sentence() is not None, timeout_s, "a sentence")
        return sentence()

    def inject(self, *params: float, confirmation: int = 0) -> tuple[int, str]:
        """MAV_CMD_INJECT_FAILURE: the ACK's result and the sentence that follows it."""
        result = self.command(INJECT, *params, confirmation=confirmation)
        return result, self.said_after_ack(INJECT)


def _sentences(msgs) -> list[str]:
    """The STATUSTEXTs of ``msgs``, chunks (same non-zero ``id``) joined, complete ones only."""
    out, chunks = [], {}
    for msg in msgs:
        if msg.get_type() != "STATUSTEXT":
            continue
        if msg.id == 0:
            out.append(msg.text)
            continue
        chunks.setdefault(msg.id, []).append(msg.text)
        if len(msg.text) < 50:
            out.append("".join(chunks.pop(msg.id)))
    return out


@pytest.fixture
def served():
    """A planar vehicle on a real UDP socket and a pymavlink ground station talking to it."""
    with UdpVehicleServer(Vehicle("planar-hex")) as server:
        gcs = Gcs(server.address[1])
        try:
            yield server, gcs
        finally:
            gcs.close()


def _events(server) -> list:
    with server.lock:
        return server.vehicle.pop_events()


# --- the vehicle ---------------------------------------------------------------------------


@pytest.mark.parametrize(("failure_type", "instance", "sentence", "events"), [
    (OFF, 6, "Failure injected: rotor 6 off", [FailureInjected(6, 0.0, OFF)]),
    (SLOW, 3, "Failure injected: rotor 3 slow (50 % thrust)", [FailureInjected(3, 0.5, SLOW)]),
    (OFF, 0, "Failure injected: all rotors off", [FailureInjected(r, 0.0, OFF) for r in range(1, 7)]),
])
def test_an_accepted_motor_failure_is_acked_said_and_injected_per_rotor(served, failure_type, instance,
                                                                        sentence, events):
    server, gcs = served
    assert gcs.inject(MOTOR, failure_type, instance) == (ACCEPTED, sentence)
    assert _events(server) == events


def test_type_ok_restores_a_rotor_and_instance_zero_restores_all(served):
    server, gcs = served
    assert gcs.inject(MOTOR, OFF, 6) == (ACCEPTED, "Failure injected: rotor 6 off")
    assert gcs.inject(MOTOR, OK, 6) == (ACCEPTED, "Failure cleared: rotor 6 restored")
    assert gcs.inject(MOTOR, OK, 0) == (ACCEPTED, "Failure cleared: all rotors restored")
    assert _events(server) == [FailureInjected(6, 0.0, OFF), FailureInjected(6, 1.0, OK),
                               *[FailureInjected(r, 1.0, OK) for r in range(1, 7)]]


@pytest.mark.parametrize(("params", "result", "sentence"), [
    ((m.FAILURE_UNIT_SENSOR_GPS, OFF, 0), UNSUPPORTED,
     "Failure injection refused: hexlink fails motors only (unit 101), not unit 4 (SENSOR_GPS)"),
    ((MOTOR, STUCK, 1), UNSUPPORTED,
     "Failure injection refused: a motor takes type OK, OFF or SLOW, not type 2 (STUCK)"),
    ((MOTOR, OFF, 7), DENIED, "Failure injection refused: there is no rotor 7 (instance 1-6, or 0 for all)"),
    ((MOTOR, OFF, math.nan), DENIED, "Failure injection refused: param3 (the instance) is not a number"),
    ((math.nan, OFF, 1), UNSUPPORTED, "Failure injection refused: param1 (the unit) is not a number"),
])
def test_what_a_rotor_cannot_take_is_refused_with_one_sentence_and_injects_nothing(served, params, result,
                                                                                   sentence):
    server, gcs = served
    assert gcs.inject(*params) == (result, sentence)
    assert _events(server) == []


def test_sys_failure_en_zero_denies_injection_naming_the_parameter(served):
    server, gcs = served
    gcs.conn.mav.param_set_send(1, 1, b"SYS_FAILURE_EN", 0.0, m.MAV_PARAM_TYPE_REAL32)
    value = gcs.receive(lambda msg: msg.get_type() == "PARAM_VALUE" and msg.param_id == "SYS_FAILURE_EN",
                        5.0, "SYS_FAILURE_EN's PARAM_VALUE")
    assert value.param_value == 0.0
    assert gcs.inject(MOTOR, OFF, 6) == (DENIED, "Failure injection refused: SYS_FAILURE_EN is 0")
    # Denied whatever is asked: the switch is checked first.
    assert gcs.inject(m.FAILURE_UNIT_SENSOR_GPS, OFF, 0) == (DENIED, "Failure injection refused: SYS_FAILURE_EN is 0")
    assert _events(server) == []
    gcs.conn.mav.param_set_send(1, 1, b"SYS_FAILURE_EN", 1.0, m.MAV_PARAM_TYPE_REAL32)
    gcs.receive(lambda msg: msg.get_type() == "PARAM_VALUE" and msg.param_id == "SYS_FAILURE_EN"
                and msg.param_value == 1.0, 5.0, "SYS_FAILURE_EN back at 1")
    assert gcs.command(INJECT, MOTOR, OFF, 6) == ACCEPTED
    assert _events(server) == [FailureInjected(6, 0.0, OFF)]


def test_a_retry_of_an_accepted_injection_is_accepted_again_and_not_executed_twice(served):
    server, gcs = served
    assert gcs.inject(MOTOR, OFF, 2) == (ACCEPTED, "Failure injected: rotor 2 off")
    assert gcs.command(INJECT, MOTOR, OFF, 2, confirmation=1) == ACCEPTED
    retried = len(gcs.seen)
    assert _events(server) == [FailureInjected(2, 0.0, OFF)]
    # No second sentence: the next STATUSTEXT after the retry's ACK is the next command's.
    assert gcs.inject(MOTOR, OFF, 9)[0] == DENIED
    texts = _sentences(gcs.seen[retried:])
    assert texts[0].startswith("Failure injection refused: there is no rotor 9"), texts


def test_mavsdks_failure_plugin_injects_and_is_denied_when_sys_failure_en_is_zero():
    """MAVSDK reads SYS_FAILURE_EN as an integer before it sends; finding hexlink's REAL32 it
    injects anyway, and the vehicle's own answer decides."""
    pytest.importorskip("mavsdk", reason="MAVSDK (pip install mavsdk>=4) is not installed")
    import asyncio

    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.failure import FailureAsync, FailureType, FailureUnit

    async def session(server) -> list:
        outcomes = []
        async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as sdk:
            await sdk.add_any_connection(f"udpout://127.0.0.1:{server.address[1]}")
            drone = await sdk.first_autopilot(timeout_s=10.0)
            assert drone is not None, "MAVSDK found no autopilot"
            failure = FailureAsync(drone)
            for enabled in (1.0, 0.0):
                with server.lock:
                    server.vehicle.params.set("SYS_FAILURE_EN", enabled)
                try:
                    await asyncio.wait_for(failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 6), 10.0)
                    outcomes.append("success")
                except Exception as exc:  # noqa: BLE001 - MAVSDK's FailureError says the result
                    outcomes.append(str(exc).split(";")[0])
        return outcomes

    with UdpVehicleServer(Vehicle("planar-hex")) as server:
        outcomes = asyncio.run(asyncio.wait_for(session(server), 60.0))
        assert outcomes == ["success", "DENIED"]
        assert _events(server) == [FailureInjected(6, 0.0, OFF)]


def test_sys_failure_en_is_served_for_both_airframes_defaulting_to_one():
    for kind in ("planar-hex", "omni-hex"):
        params = Params(airframe_kind=kind)
        # Right after the first round's parameters (their indices kept); every later one, however
        # many, comes after it.
        names = params.names
        index = names.index("SYS_FAILURE_EN")
        assert index == names.index("MIS_MAX_ALT") + 1
        assert all(names.index(later) > index for later in ("GF_ACTION", "COM_DISARM_PRFLT", "COM_OF_LOSS_T",
                                                            "BAT_LOW_THR", "COM_LOW_BAT_ACT"))
        assert params.get("SYS_FAILURE_EN") == 1.0
        assert params.failure_injection_enabled
        assert params.set("SYS_FAILURE_EN", 0.5) == "SYS_FAILURE_EN cannot be set to 0.5: it takes whole numbers only"
        assert params.set("SYS_FAILURE_EN", 0.0) is None and not params.failure_injection_enabled


# --- the plant link codec and the plant ---------------------------------------------------------


def test_the_plant_link_injection_round_trips_and_refuses_what_a_rotor_cannot_take():
    mav = mavutil.mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    raw = pack_motor_injection(mav, MotorInjection(6, 0.0, OFF), target_system=1, resend=2)
    decoded = mavutil.mavlink.MAVLink(None).decode(bytearray(raw))  # pymavlink reads the very bytes
    assert (decoded.command, decoded.target_system, decoded.target_component, decoded.confirmation) == (
        INJECT, 1, PLANT_COMPONENT_ID, 2)
    assert (decoded.param1, decoded.param2, decoded.param3, decoded.param4) == (MOTOR, OFF, 6.0, 0.0)
    assert read_motor_injection(COMMAND_LONG_LAYOUT.unpack(raw)) == MotorInjection(6, 0.0, OFF)
    for fields, why in [((4.0, 1.0, 6.0, 0.0), "unit 4 is not a motor"),
                        ((101.0, 2.0, 6.0, 0.0), "failure type 2 is not one a rotor takes"),
                        ((101.0, 1.0, 0.0, 0.0), "there is no rotor 0"),
                        ((101.0, 1.0, 6.5, 0.0), "there is no rotor 6.5"),
                        ((101.0, 1.0, 6.0, 1.5), "effectiveness 1.5 (param4) is not a fraction"),
                        ((101.0, 1.0, 6.0, math.nan), "effectiveness nan (param4) is not a fraction")]:
        got = read_motor_injection((*fields, 0.0, 0.0, 0.0, INJECT, 1, PLANT_COMPONENT_ID, 0))
        assert isinstance(got, str) and got.startswith(why), got


def test_the_announcement_reads_back():
    text = rotor_announcement(3, 0.0, 12.0)
    assert text == "rotor 3 at 0 % from t = 12.000 s" and len(text) <= 50
    assert parse_rotor_announcement(text) == (3, 0.0, 12.0)
    assert parse_rotor_announcement(rotor_announcement(6, 0.5, 4.004)) == (6, 0.5, 4.004)
    for other in ("rotor 7 at 0 % from t = 1.000 s", "rotors are fine", "hexlink plan epoch=1"):
        assert parse_rotor_announcement(other) is None


class _Companion:
    """What a companion sends the plant, packed by the plant link's own functions, and what
    the plant sends back, parsed (``tx_key``/``rx_key``: signing as on a signed link)."""

    def __init__(self, tx_key: bytes | None = None, rx_key: bytes | None = None) -> None:
        self.rx = UdpEndpoint(signing_key=rx_key, decode_ids=())  # parse only: never a socket here
        self.mav = mavutil.mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        if tx_key is not None:
            setup_signing(self.mav, tx_key, unix_time_s=time.time())
        self.reader = mavutil.mavlink.MAVLink(None)
        self._controls = MessageLayout(mavutil.mavlink.MAVLink_hil_actuator_controls_message)

    def packets(self, *datas: bytes, source=COMPANION):
        return self.rx.parse(b"".join(datas), source)

    def heartbeat(self) -> bytes:
        data = self.mav.heartbeat_encode(13, 12, 0, 0, 0).pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        return data

    def injection(self, rotor: int, effectiveness: float, failure_type: int = OFF) -> bytes:
        return pack_motor_injection(self.mav, MotorInjection(rotor, effectiveness, failure_type))

    def controls(self, time_us: int, value: float = HOVER) -> bytes:
        signing = self.mav.signing if self.mav.signing.sign_outgoing else None
        data = self._controls.pack(self.mav.seq, 1, 1, time_us, 1, *([value] * 6 + [0.0] * 10), 128,
                                   signing=signing)
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        return data

    def decode(self, out) -> list:
        """The plant's output as pymavlink messages (signature not checked)."""
        found = []
        for data, address in out:
            assert address == COMPANION
            found += [self.reader.decode(bytearray(p.raw)) for p in self.rx.parse(data, ("127.0.0.1", 1))]
        return found

    def close(self) -> None:
        self.rx.close()


@pytest.fixture
def companion():
    c = _Companion()
    yield c
    c.close()



def _notes(server: PlantServer) -> list[str]:
    """What ``server`` said: the list whose ``append`` it was given as ``say`` (read through
    the method, not an attribute set on the server: the compiled build's server has none
    to spare)."""
    return server.say.__self__  # type: ignore[attr-defined]

def _airborne_plant(airframe=PARAMS, **kw) -> PlantServer:
    """A lockstep planar plant paired with COMPANION, the vehicle 5 m up, level, at rest."""
    notes: list[str] = []
    plant = PlantServer(airframe, lockstep=True, say=notes.append, **kw)
    plant.x[4] = -5.0  # planar state: down
    return plant


def _kinds(msgs) -> list[str]:
    return [msg.get_type() for msg in msgs]


def test_the_plant_applies_an_injection_from_the_state_it_answers_acks_and_announces_once(companion):
    plant = _airborne_plant()
    plant.handle(companion.packets(companion.heartbeat()), COMPANION, 0.0)
    # Two hover periods, then rotor 6 off in the datagram answering t = 8 ms.
    for k, stamp in enumerate((0, 4000)):
        plant.handle(companion.packets(companion.controls(stamp)), COMPANION, 0.001 * (k + 1))
    out = companion.decode(plant.handle(companion.packets(companion.injection(6, 0.0), companion.controls(8000)),
                                        COMPANION, 0.003))
    # The state that follows carries the announcement: the failure took effect at its first step.
    assert _kinds(out) == ["COMMAND_ACK", "ODOMETRY", "HIL_STATE_QUATERNION", "STATUSTEXT"]
    ack, text = out[0], out[3]
    assert (ack.command, ack.result, ack.result_param2, ack.target_system, ack.target_component) == (
        INJECT, ACCEPTED, 6, 1, 1)
    assert text.text == "rotor 6 at 0 % from t = 0.008 s" and text.get_srcComponent() == PLANT_COMPONENT_ID
    assert _notes(plant)[-2:] == ["hexsim plant: rotor 6 OFF (0 %) injected by the companion",
                                "hexsim plant: rotor 6 at 0 % from t = 0.008 s"]
    assert plant.rotor_effectiveness == [1.0] * 5 + [0.0] and plant.counters.injections_applied == 1
    # The same injection again (a re-send): acknowledged, not announced, nothing changes.
    out = companion.decode(plant.handle(companion.packets(companion.injection(6, 0.0), companion.controls(12000)),
                                        COMPANION, 0.004))
    assert _kinds(out) == ["COMMAND_ACK", "ODOMETRY", "HIL_STATE_QUATERNION"]
    assert plant.counters.injections_applied == 1
    # Restored: said, and the physics is the ideal plant's own step again.
    out = companion.decode(plant.handle(companion.packets(companion.injection(6, 1.0, OK), companion.controls(16000)),
                                        COMPANION, 0.005))
    assert [msg.text for msg in out if msg.get_type() == "STATUSTEXT"] == ["rotor 6 at 100 % from t = 0.016 s"]
    assert plant.physics.effectiveness == [1.0] * 6


def test_rotor_6_lost_in_a_hover_rolls_left_pitches_down_and_yaws_right(companion):
    """Rotor 6 sits at 330 deg (front, left of the nose) and spins so that its reaction
    torque pushes the nose left (eq. 3: U2 = k_r (T1 - T2 + T3 - T4 + T5 - T6)): without it
    the front-left sinks and the nose yaws right, so p < 0, q < 0, r > 0 (FRD). Ideal rotors,
    so the thrust is gone at once and the sizes below are the geometry's."""
    runs = {}
    for failed in (False, True):
        plant = _airborne_plant(dataclasses.replace(PARAMS, motor_time_constant_s=0.0))
        plant.handle(companion.packets(companion.heartbeat()), COMPANION, 0.0)
        for step in range(5):  # 20 ms of hover thrust, open loop (later the tilt mixes the rates)
            first = [companion.injection(6, 0.0)] if failed and step == 0 else []
            plant.handle(companion.packets(*first, companion.controls(step * 4000)), COMPANION, 0.001 * step)
        runs[failed] = plant.vehicle_state().body_rates_radps
    assert runs[False] == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    p, q, r = runs[True]
    assert p < -1.0 and q < -2.0 and r > 0.4, runs[True]


def test_only_the_companion_may_inject_and_what_the_plant_cannot_apply_is_denied(companion):
    plant = _airborne_plant()
    # Before any pairing an injection never pairs: refused, said once.
    assert plant.handle(companion.packets(companion.injection(6, 0.0), source=STRANGER), STRANGER, 0.0) == []
    plant.handle(companion.packets(companion.heartbeat()), COMPANION, 0.0)
    assert plant.peer == COMPANION
    # A stranger after pairing is foreign: dropped unparsed.
    assert plant.handle(companion.packets(companion.injection(6, 0.0), source=STRANGER), STRANGER, 0.1) == []
    assert plant.counters.injections_refused == 1 and plant.counters.foreign_datagrams == 1
    # From the companion, a rotor that does not exist: DENIED, said, nothing applied.
    bad = COMMAND_LONG_LAYOUT.pack(0, 1, 1, float(MOTOR), float(OFF), 7.0, 0.0, 0.0, 0.0, 0.0, INJECT, 1,
                                   PLANT_COMPONENT_ID, 0)
    [ack] = companion.decode(plant.handle(companion.packets(bad), COMPANION, 0.2))
    assert (ack.command, ack.result) == (INJECT, DENIED)
    assert _notes(plant)[-1].startswith("hexsim plant: failure injection refused: there is no rotor 7")
    # Addressed to another component: not the plant's business.
    other = COMMAND_LONG_LAYOUT.pack(0, 1, 1, float(MOTOR), float(OFF), 6.0, 0.0, 0.0, 0.0, 0.0, INJECT, 1, 1, 0)
    assert plant.handle(companion.packets(other), COMPANION, 0.3) == []
    assert plant.rotor_effectiveness == [1.0] * 6 and plant.counters.injections_applied == 0
    assert sum("only the plant's companion" in line for line in _notes(plant)) == 1


def test_on_a_signed_plant_link_only_signed_injections_count_and_a_resent_one_is_ignored():
    key = key_from_passphrase("injections under test")
    signed, unsigned = _Companion(tx_key=key, rx_key=key), _Companion(rx_key=key)
    try:
        plant = _airborne_plant(signing_key=key)
        plant.sync_signing_clock(time.time())
        plant.handle(signed.packets(signed.heartbeat()), COMPANION, 0.0)
        assert plant.peer == COMPANION
        plant.handle(unsigned.packets(unsigned.injection(6, 0.0)), COMPANION, 0.1)
        assert plant.counters.unsigned_refused == 1 and plant.rotor_effectiveness[5] == 1.0
        answer = signed.injection(6, 0.0) + signed.controls(0)
        out = plant.handle(signed.packets(answer), COMPANION, 0.2)
        assert plant.rotor_effectiveness[5] == 0.0 and len(out) == 2  # ACK; the state with its STATUSTEXT
        # The same answer again (lockstep: a re-sent state's re-sent answer): a replay that
        # was taken the first time, not an unsigned stranger.
        plant.handle(signed.packets(answer), COMPANION, 0.3)
        assert plant.counters.unsigned_refused == 1 and plant.counters.controls_stale == 1
        assert plant.counters.injections_applied == 1
    finally:
        signed.close()
        unsigned.close()


# --- the companion and the plant joined without sockets -----------------------------------------


class _SeamWatch:
    """The core's fault-tolerant seam watched from its ``on_step`` hook: (rotor,
    effectiveness, time_s, steps before the step) of each failure the core learnt at a
    control step (it hands each to :meth:`CompanionCore.controller_failure_report` before the
    controller steps). A hook, not a subclass: the compiled build's core is a native class,
    which an interpreted class cannot extend."""

    def __init__(self) -> None:
        self.core: CompanionCore | None = None
        self.seam: list[tuple] = []

    def __call__(self, record) -> None:
        core = self.core
        assert core is not None
        for report in core.reported_failures[len(self.seam):]:
            self.seam.append((report.rotor, report.effectiveness, report.time_s, core.steps - 1))


def _gcs_packets(command_long) -> list[Packet]:
    gcs = mavutil.mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    raw = command_long.pack(gcs)
    reader = mavutil.mavlink.MAVLink(None)
    return [Packet(p.msgid, p.sysid, p.compid, p.raw, reader.decode(bytearray(p.raw))) for p in split_frames(raw)]


def _hover_with_failure(inject_at_s: float | None, *, log=None, lose_answer_at_s: float | None = None,
                        lose_ack: bool = False, end_s: float = 5.0):
    """Take off to 5 m and hover, with the companion and the lockstep plant joined in this
    process (wall clock = sim time); at ``inject_at_s`` a ground station's
    ``failure motor off -i 6`` reaches the companion between two steps. Returns the states,
    the core, the plant and the seam watch."""
    airframe = load_airframe("planar-hex")
    vehicle = Vehicle("planar-hex")
    plant = PlantServer(airframe, lockstep=True, say=lambda line: None)
    plant.reset_counter = 0
    watch = _SeamWatch()
    core = CompanionCore(vehicle, airframe, "path", plant_address=COMPANION, log=log, say=lambda line: None,
                         gcs_mav=mavutil.mavlink.MAVLink(None, srcSystem=1, srcComponent=1), start_wall_s=0.0,
                         on_step=watch)
    watch.core = core
    wall = 0.0
    outbox = []
    for send in core.tick(wall):
        outbox += plant.handle(split_frames(send.data), COMPANION, wall)
    states, injected, lost = [], False, False
    while outbox and core.now_s < end_s:
        data, _ = outbox.pop(0)
        if lose_ack and not lost and split_frames(data)[0].msgid == m.MAVLINK_MSG_ID_COMMAND_ACK:
            lost = True
            continue
        answers = [s.data for s in core.on_plant([data], wall) if s.link is Link.PLANT]
        if not answers:
            continue
        wall = core.now_s
        if core.steps == 1:
            vehicle.arm(wall)
            vehicle.takeoff(wall, 5.0)
        if not states or states[-1].time_s != core.last_state.time_s:  # a re-sent state is no new step
            states.append(core.last_state)
        if inject_at_s is not None and not injected and wall >= inject_at_s:
            injected = True
            core.on_gcs(_gcs_packets(mavutil.mavlink.MAVLink_command_long_message(1, 1, INJECT, 0, MOTOR, OFF, 6,
                                                                                   0, 0, 0, 0)),
                        ("127.0.0.1", 14550), wall)
        if lose_answer_at_s is not None and abs(wall - lose_answer_at_s) < 1e-9:
            lose_answer_at_s = None
            outbox += plant.poll(wall + plant.resend_s)  # the answer lost: the plant re-sends the state
            continue
        outbox += plant.handle(split_frames(answers[0]), COMPANION, wall)
        outbox += plant.poll(wall)
    return states, core, plant, watch


def test_the_failure_reaches_the_seam_and_the_plant_at_the_same_control_step():
    states, core, plant, watch = _hover_with_failure(3.0, end_s=3.2)
    [report] = core.reported_failures
    assert report.rotor == 6 and report.effectiveness == 0.0
    # Reported at the first step after the command, before the controller stepped on it...
    assert watch.seam == [(6, 0.0, report.time_s, round(report.time_s / 0.004))]
    assert 3.0 < report.time_s <= 3.004 + 1e-9
    # ... and applied by the plant from that very state.
    assert plant.rotor_effectiveness[5] == 0.0 and plant.counters.injections_applied == 1
    assert core.injections_sent == 1 and core.injections_acknowledged == 1
    # The controller knew from that step on: it flies on five rotors, and the LAND it asked
    # for is in force (without that knowledge rotor 6's loss yaws the nose right at once).
    after = [s for s in states if s.time_s > report.time_s]
    assert max(abs(s.body_rates_radps[2]) for s in after) < 0.05
    assert core.vehicle.mode == Mode.LAND


def test_a_failure_at_a_given_control_step_gives_the_same_flight_on_every_run():
    first, _, _, _ = _hover_with_failure(3.0, end_s=3.6)
    second, _, _, _ = _hover_with_failure(3.0, end_s=3.6)
    healthy, _, _, _ = _hover_with_failure(None, end_s=3.6)
    assert first == second
    assert first != healthy and first[:750] == healthy[:750]  # the same until the failure (3.0 s)
    # Lost packets change nothing: a lost answer carrying the injection is re-sent whole with
    # the re-sent state; a lost ACK makes the companion send the injection again 0.1 s later,
    # which the plant acknowledges without a second announcement.
    lost_answer, core, plant, _ = _hover_with_failure(3.0, lose_answer_at_s=3.004, end_s=3.6)
    assert lost_answer == first and core.resent_answers == 1
    lost_ack, core, plant, _ = _hover_with_failure(3.0, lose_ack=True, end_s=3.6)
    assert lost_ack == first
    assert core.injections_sent == 2 and core.injections_acknowledged == 1 and plant.counters.injections_applied == 1


def test_the_log_holds_the_injection_before_the_controls_and_still_replays(tmp_path):
    path = tmp_path / "failure.tlog"
    with TlogWriter(path) as log:
        _, core, _, _ = _hover_with_failure(3.0, log=log, end_s=4.0)
    records = list(read_tlog(path, types=("COMMAND_LONG", "COMMAND_ACK", "STATUSTEXT", "HIL_ACTUATOR_CONTROLS")))
    kinds = [(msg.get_type(), getattr(msg, "target_component", None)) for _, msg in records]
    to_plant = kinds.index(("COMMAND_LONG", PLANT_COMPONENT_ID))
    assert kinds[to_plant + 1][0] == "HIL_ACTUATOR_CONTROLS"  # the same answer, injection first
    time_us, controls = records[to_plant + 1]
    assert controls.time_usec == round(core.reported_failures[0].time_s * 1e6) == time_us
    texts = [msg.text for _, msg in records if msg.get_type() == "STATUSTEXT"]
    assert "Failure injected: rotor 6 off" in texts
    assert rotor_announcement(6, 0.0, core.reported_failures[0].time_s) in texts
    result = replay(path)
    assert result.max_abs_control_diff == 0.0 and not result.diverged
    report = make_report(path)
    assert [(f["kind"], f["rotors"], f["effectiveness"]) for f in report["failures"]] == [
        ("command", [6], 0.0), ("plant", [6], 0.0)]


# --- the SITL pair, lockstep, a pymavlink ground station ---------------------------------------


def test_failure_motor_off_over_mavlink_in_a_lockstep_hover_reaches_the_plant_and_the_report(tmp_path):
    log_path = tmp_path / "sitl.tlog"
    port = free_udp_port()
    stop = threading.Event()
    box: dict = {}
    errors: list[BaseException] = []
    steps: list = []

    def on_loop(loop) -> None:
        loop.core.on_step = steps.append
        box["core"] = loop.core

    def serve() -> None:
        try:
            serve_sitl(PARAMS, "planar-hex", "path",
                       SitlOptions(lockstep=True, gcs_port=port, log_path=str(log_path)), stop.is_set,
                       on_loop=on_loop)
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    server = threading.Thread(target=serve, name="injection-sitl", daemon=True)
    server.start()
    gcs = Gcs(port)
    try:
        wait_until(lambda: "core" in box or errors, 30.0, "the SITL pair")
        assert not errors, errors
        core = box["core"]
        gcs.receive(lambda msg: msg.get_type() == "HEARTBEAT" and msg.type == m.MAV_TYPE_HEXAROTOR, 20.0,
                    "the vehicle's heartbeat")
        wait_until(lambda: gcs.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED, 20.0, "the vehicle to arm")
        assert gcs.command(m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan) == ACCEPTED
        wait_until(lambda: core.last_state is not None and core.last_state.position_ned_m[2] < -4.9, 60.0,
                   "the climb to 5 m")
        # PX4's `failure motor off -i 6`
        assert gcs.inject(MOTOR, OFF, 6) == (ACCEPTED, "Failure injected: rotor 6 off")
        [report] = wait_until(lambda: list(core.reported_failures), 10.0, "the failure to reach the core")
        assert report == FailureReport(6, 0.0, report.time_s)
        wait_until(lambda: core.injections_acknowledged, 10.0, "the plant's COMMAND_ACK")
        # Told of the loss, the controller flies on five rotors at once (the PNPNPN layout
        # gives up its heading): the vehicle says so, reports CRITICAL and switches to LAND,
        # and comes down softly where it was.
        gcs.receive(lambda msg: msg.get_type() == "STATUSTEXT"
                    and msg.text.startswith("Motor 6 failure reported: yaw given up, landing"), 20.0,
                    "the vehicle's word on the failure")
        gcs.receive(lambda msg: msg.get_type() == "HEARTBEAT" and msg.type == m.MAV_TYPE_HEXAROTOR
                    and msg.custom_mode == custom_mode_of(Mode.LAND) and msg.system_status == m.MAV_STATE_CRITICAL,
                    20.0, "a CRITICAL heartbeat in AUTO.LAND")
        wait_until(lambda: not core.vehicle.armed, 120.0, "the landing and the disarm")
        after = [r.state for r in steps[:] if r.state.time_s > report.time_s]
        assert max(math.degrees(tilt_rad(s)) for s in after) < 30.0
        airborne = [s for s in after if s.position_ned_m[2] < -1e-3]
        assert airborne[-1].velocity_ned_mps[2] <= 1.0, [s.velocity_ned_mps[2] for s in airborne[-20:]]  # touchdown
        assert math.hypot(after[-1].position_ned_m[0], after[-1].position_ned_m[1]) < 2.0
    finally:
        stop.set()
        server.join(timeout=20.0)
        gcs.close()
    assert not errors, errors
    records = list(read_tlog(log_path, types=("COMMAND_LONG", "COMMAND_ACK", "STATUSTEXT")))
    commands = [(msg.get_srcSystem(), msg.target_component) for _, msg in records
                if msg.get_type() == "COMMAND_LONG" and msg.command == INJECT]
    assert commands[:2] == [(255, 1), (1, PLANT_COMPONENT_ID)]  # the ground station's, then the plant's copy
    announcement = rotor_announcement(6, 0.0, report.time_s)
    assert announcement in [msg.text for _, msg in records if msg.get_type() == "STATUSTEXT"]
    done = subprocess.run(hexlink_command("report", str(log_path), "--json"), capture_output=True, text=True,
                          timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    failures = json.loads(done.stdout)["failures"]
    assert [(f["kind"], f["rotors"], f["effectiveness"]) for f in failures] == [
        ("command", [6], 0.0), ("plant", [6], 0.0)]
    assert failures[1]["text"] == announcement
    text = subprocess.run(hexlink_command("report", str(log_path)), capture_output=True, text=True,
                          timeout=120, check=False).stdout
    assert "rotor 6 off: MAV_CMD_INJECT_FAILURE from 255/190 accepted" in text and announcement in text
    assert not replay(log_path).diverged
