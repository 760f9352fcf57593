"""hexlink.companion.core: the companion's rules with no socket, fed by sim.plant.PlantServer.

The plant state machine builds the very datagrams the companion gets over UDP; ground-station
messages are packed and decoded by pymavlink as a GCS would send them. Wall time is passed
in, so every rule (re-sent states, silence, timers) is checked without waiting.
"""

from __future__ import annotations

import pytest
from make_golden_logs import pose_mission
from pymavlink.dialects.v20 import ardupilotmega as apm

from hexlink.airframe import PlanarHexParams
from hexlink.companion.core import CompanionCore, Link, Send, StepRecord
from hexlink.companion.mission_start import MissionStarter
from hexlink.errors import UserError
from hexlink.flight_plan import PlanKind
from hexlink.plant_link import CONTROLS_LAYOUT, ODOMETRY_LAYOUT
from hexlink.vehicle import Vehicle
from hexlink.wire import Packet, split_frames
from sim.plant import PlantServer

PLANT = ("127.0.0.1", 4560)
COMPANION = ("127.0.0.1", 40000)
GCS_A = ("127.0.0.1", 50001)
GCS_B = ("127.0.0.1", 50002)
QGC = ("127.0.0.1", 14550)
PERIOD_S = 0.02
MISSION = pose_mission([(4.0, 0.0, -2.0), (8.0, 0.0, -2.0)])


class _Log:
    """A LogSink that keeps what it is given."""

    def __init__(self):
        self.records: list[tuple[int, bytes]] = []

    def write(self, data, time_us: int) -> None:
        raw = data if isinstance(data, (bytes, bytearray)) else data.pack(apm.MAVLink(None, 1, 1))
        self.records.append((time_us, bytes(raw)))

    def types(self) -> list[str]:
        parser = apm.MAVLink(None)
        return [parser.decode(bytearray(raw)).get_type() for _, raw in self.records]

    def texts(self) -> list[str]:
        parser = apm.MAVLink(None)
        msgs = [parser.decode(bytearray(raw)) for _, raw in self.records]
        return [m.text for m in msgs if m.get_type() == "STATUSTEXT"]


class _Pair:
    """A PlantServer and a CompanionCore joined by hand (lockstep, wall clock = sim time)."""

    def __init__(self, *, mission=MISSION, gcs: bool = True):
        self.airframe = PlanarHexParams()
        self.vehicle = Vehicle(self.airframe.kind, tuple(MISSION.home))
        self.starter = MissionStarter(self.vehicle, mission) if mission is not None else None
        self.plant = PlantServer(self.airframe, lockstep=True, control_period_s=PERIOD_S,
                                 home=MISSION.home, say=lambda _line: None)
        self.plant.reset_counter = 0
        self.log = _Log()
        self.lines: list[str] = []
        self.steps: list[StepRecord] = []
        self.gcs_mav = apm.MAVLink(None, srcSystem=1, srcComponent=1) if gcs else None
        self.core = CompanionCore(self.vehicle, self.airframe, "path", plant_address=PLANT,
                                  gcs_mav=self.gcs_mav, gcs_push_to=[QGC] if gcs else (),
                                  log=self.log, control_period_s=PERIOD_S, say=self.lines.append,
                                  on_state=self.starter, on_step=self.steps.append, start_wall_s=0.0)
        self.wall = 0.0
        self.inbox: list[bytes] = []  # datagrams from the plant, not yet handed to the core
        self._to_plant(self.core.tick(self.wall))  # the HEARTBEAT: the plant sends its first state

    def _to_plant(self, sends: list[Send]) -> list[Send]:
        for data, address, link in sends:
            if link is Link.PLANT:
                assert address == PLANT
                self.inbox += [d for d, _ in self.plant.handle(split_frames(data), COMPANION, self.wall)]
        return sends

    def state(self) -> bytes:
        """The next state datagram from the plant (answering the last controls); what comes
        before it (the plant's HEARTBEAT) goes to the core as it would over UDP."""
        while self.inbox:
            datagram = self.inbox.pop(0)
            if _is_state(datagram):
                return datagram
            assert self.core.on_plant([datagram], self.wall) == []
        raise AssertionError("the plant has no state to send")

    def feed(self, datagram: bytes) -> list[Send]:
        """One plant datagram to the core; the controls go back to the plant."""
        self.wall = max(self.wall, _time_s(datagram))  # the wall clock is sim time
        return self._to_plant(self.core.on_plant([datagram], self.wall))

    def fly(self, steps: int) -> None:
        for _ in range(steps):
            self.feed(self.state())
            self._to_plant(self.core.tick(self.wall))


def _time_s(datagram: bytes) -> float:
    odometry = [p for p in split_frames(datagram) if p.msgid == apm.MAVLINK_MSG_ID_ODOMETRY]
    return ODOMETRY_LAYOUT.unpack(odometry[0].raw)[0] / 1e6 if odometry else 0.0


def _is_state(datagram: bytes) -> bool:
    return any(p.msgid == apm.MAVLINK_MSG_ID_ODOMETRY for p in split_frames(datagram))


def _plant_sends(sends: list[Send]) -> list[bytes]:
    return [s.data for s in sends if s.link is Link.PLANT]


def _gcs_packet(msg, sysid: int = 255, compid: int = 190) -> Packet:
    """``msg`` as a ground station sends it, decoded as the link hands it to the core."""
    raw = bytes(msg.pack(apm.MAVLink(None, srcSystem=sysid, srcComponent=compid)))
    return Packet(msg.id, sysid, compid, raw, apm.MAVLink(None).decode(bytearray(raw)))


def _controls(data: bytes) -> tuple:
    return CONTROLS_LAYOUT.unpack(data)


# -- the plant link ---------------------------------------------------------------------------


def test_each_state_gets_one_answer_stamped_with_its_time_and_a_resent_state_the_same_bytes():
    pair = _Pair(gcs=False)
    pair.fly(10)
    state = pair.state()
    first = _plant_sends(pair.core.on_plant([state], pair.wall))
    assert len(first) == 1 and pair.core.steps == 11
    time_us = ODOMETRY_LAYOUT.unpack(split_frames(state)[0].raw)[0]
    assert _controls(first[0])[0] == time_us and _controls(first[0])[-1] != 0  # armed, flying
    # The answer was lost: the plant re-sends the same state after its timeout.
    resent = [d for d, _ in pair.plant.poll(pair.wall + pair.plant.resend_s) if _is_state(d)]
    assert resent == [state]
    again = _plant_sends(pair.core.on_plant(resent, pair.wall))
    assert again == first  # the very same packet, sequence number included
    assert pair.core.steps == 11 and pair.core.resent_answers == 1  # no second controller step
    # Both answers are in the log, at the same time.
    answers = [(t, raw) for t, raw in pair.log.records if raw == first[0]]
    assert len(answers) == 2 and answers[0][0] == answers[1][0] == time_us


def test_the_answer_is_the_first_send_of_a_step():
    pair = _Pair()
    pair.core.on_gcs([_gcs_packet(apm.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))], GCS_A, 0.0)
    for _ in range(30):
        sends = pair.feed(pair.state())
        assert sends[0].link is Link.PLANT and all(s.link is Link.GCS for s in sends[1:])


def test_backlog_steps_only_the_last_five_new_states_and_logs_the_others():
    pair = _Pair(gcs=False)
    pair.fly(1)
    base = ODOMETRY_LAYOUT.unpack(split_frames(pair.state())[0].raw)
    datagrams = []
    for k in range(1, 8):  # seven new states at once: the companion is far behind
        fields = (base[0] + k * 20_000,) + base[1:]
        datagrams.append(ODOMETRY_LAYOUT.pack(k, 1, 25, *fields))
    records = len(pair.log.records)
    answers = _plant_sends(pair.core.on_plant(datagrams, pair.wall))
    assert [_controls(a)[0] for a in answers] == [base[0] + k * 20_000 for k in range(3, 8)]
    assert pair.core.steps == 6
    logged = pair.log.records[records:]
    assert sum(raw in datagrams for _, raw in logged) == 7  # every state is logged


def test_a_non_finite_state_is_logged_not_answered():
    pair = _Pair(gcs=False)
    pair.fly(2)
    fields = list(ODOMETRY_LAYOUT.unpack(split_frames(pair.state())[0].raw))
    fields[1] = float("nan")
    bad = ODOMETRY_LAYOUT.pack(0, 1, 25, *fields)
    assert pair.core.on_plant([bad], pair.wall) == []
    assert pair.core.bad_states == 1 and pair.log.records[-1][1] == bad


def test_plant_silence_and_return_are_reported_and_the_clock_runs_on_the_wall():
    pair = _Pair()
    pair.fly(5)
    t = pair.core.now_s
    assert not pair.core.plant_silent
    sends = pair.core.tick(pair.wall + 0.35)
    assert pair.core.plant_silent
    assert any("no state from the plant at 127.0.0.1:4560 for 0.3 s" in line for line in pair.lines)
    texts = [apm.MAVLink(None).decode(bytearray(s.data)) for s in sends if s.link is Link.GCS]
    assert any(m.get_type() == "STATUSTEXT" and m.text.startswith("no state from the plant") for m in texts)
    assert pair.core.now_s == pytest.approx(t + 0.35, abs=1e-6)  # companion time goes on
    pair.feed(pair.state())
    assert not pair.core.plant_silent and any("plant state is back" in line for line in pair.lines)
    assert pair.core.now_s >= t + 0.35  # and never goes back


def test_a_restarted_plant_is_reported_and_the_controller_rebuilt():
    pair = _Pair(gcs=False)
    pair.fly(20)
    rebuilds, epoch_controller = pair.core.rebuilds, pair.core.controller
    fields = list(ODOMETRY_LAYOUT.unpack(split_frames(pair.state())[0].raw))
    fields[58] = 7  # a new reset_counter: another plant process
    now = pair.core.now_s
    answers = _plant_sends(pair.core.on_plant([ODOMETRY_LAYOUT.pack(0, 1, 25, *fields)], pair.wall))
    assert len(answers) == 1 and pair.core.rebuilds == rebuilds + 1
    assert pair.core.controller is not epoch_controller
    assert any("the plant restarted" in line for line in pair.lines)
    assert pair.core.now_s >= now


# -- plans, gains and the log -----------------------------------------------------------------


def test_the_log_opens_with_the_preamble_and_a_plan_marker_precedes_each_rebuild():
    pair = _Pair()
    assert pair.log.texts()[0].startswith("hexlink airframe=planar-hex controller=path")
    pair.fly(3)
    assert pair.core.rebuilds == 1 and pair.vehicle.plan.kind == PlanKind.MISSION
    types = pair.log.types()
    assert any(t.startswith("hexlink plan") for t in pair.log.texts())
    assert types.index("STATUSTEXT") < types.index("ODOMETRY") < types.index("HIL_ACTUATOR_CONTROLS")
    # A ground station asks for AUTO.LOITER: a new plan epoch, so a rebuild at the next state.
    hold = apm.MAVLink_command_long_message(1, 1, apm.MAV_CMD_DO_SET_MODE, 0,
                                            apm.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 3, 0, 0, 0, 0)
    replies = pair.core.on_gcs([_gcs_packet(hold)], GCS_A, pair.wall)
    acks = [apm.MAVLink(None).decode(bytearray(s.data)) for s in replies]
    assert any(m.get_type() == "COMMAND_ACK" and m.result == apm.MAV_RESULT_ACCEPTED for m in acks)
    epoch = pair.vehicle.plan.epoch
    before = len(pair.log.records)
    sends = pair.feed(pair.state())
    assert pair.core.rebuilds == 2 and pair.steps[-1].plan.epoch == epoch
    assert any(t.startswith("hexlink plan") for t in _slice(pair.log, before).texts())
    # The marker is logged before the answer to the state that caused it.
    answer_at = next(i for i, (_, raw) in enumerate(pair.log.records) if raw == _plant_sends(sends)[0])
    marker_at = max(i for i, (_, raw) in enumerate(pair.log.records[:answer_at]) if b"hexlink plan" in raw)
    assert before <= marker_at < answer_at


def _slice(log: _Log, start: int) -> _Log:
    out = _Log()
    out.records = log.records[start:]
    return out


def test_gains_set_in_flight_swap_the_gains_on_the_same_route():
    pair = _Pair()
    pair.fly(10)
    controller = pair.core.controller
    param_set = apm.MAVLink_param_set_message(1, 1, b"PATH_KP", 2.0, apm.MAV_PARAM_TYPE_REAL32)
    pair.core.on_gcs([_gcs_packet(param_set)], GCS_A, pair.wall)
    pair.fly(1)
    assert pair.core.gains_changes == 1 and pair.core.rebuilds == 1  # not a new plan
    assert pair.core.controller is not controller and pair.core.controller.route is controller.route
    assert pair.core.controller.path_gains.position_kp == 2.0
    assert any(t.startswith("hexlink params") for t in pair.log.texts())


# -- ground stations --------------------------------------------------------------------------


def test_replies_to_the_sender_go_to_it_alone_and_the_rest_to_every_station():
    pair = _Pair()
    hb = apm.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    assert pair.core.on_gcs([_gcs_packet(hb, 255, 190)], GCS_A, 0.0) == []
    pair.core.on_gcs([_gcs_packet(hb, 245, 190)], GCS_B, 0.0)
    sends = pair.core.on_gcs([_gcs_packet(apm.MAVLink_mission_request_list_message(1, 1, 0), 255, 190)],
                             GCS_A, 0.0)
    counts = [s for s in sends if apm.MAVLink(None).decode(bytearray(s.data)).get_type() == "MISSION_COUNT"]
    assert [s.address for s in counts] == [GCS_A]  # to the asker only
    pair.fly(60)  # a second of telemetry
    heartbeats = [s for s in pair.core.tick(pair.wall + 1.0) if s.link is Link.GCS]
    addresses = {s.address for s in heartbeats}
    assert addresses == {GCS_A, GCS_B, QGC}  # every station, and QGroundControl's port


def test_without_a_gcs_link_nothing_goes_to_ground_stations():
    pair = _Pair(gcs=False)
    pair.fly(60)
    assert all(s.link is Link.PLANT for s in pair.core.tick(pair.wall + 1.0))


def test_an_unknown_controller_is_one_sentence():
    with pytest.raises(UserError, match="flies the omni-hex airframe"):
        CompanionCore(Vehicle("planar-hex"), PlanarHexParams(), "lyapunov", plant_address=PLANT)


def test_nothing_in_hexlink_imports_sim():
    """hexlink is what runs on the drone: the world (sim, the SITL launcher) stays outside,
    and the command table names sim modules by string only."""
    import ast
    from pathlib import Path

    import hexlink

    offenders = []
    for path in Path(hexlink.__file__).parent.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([node.module or ""] if isinstance(node, ast.ImportFrom)
                     else [a.name for a in node.names] if isinstance(node, ast.Import) else [])
            offenders += [f"{path.name}: {n}" for n in names if n == "sim" or n.startswith("sim.")]
    assert offenders == []
