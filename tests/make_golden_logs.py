"""Regenerate the golden flight logs in ``tests/data`` and their expected JSON: the one
script that makes them (STYLE.md, pyulog's habit).

Run from anywhere::

    /work/venv/bin/python tests/make_golden_logs.py            # rewrite tests/data
    /work/venv/bin/python tests/make_golden_logs.py --check    # only say what is stale
    /work/venv/bin/python tests/make_golden_logs.py --sitl     # record with the real pair

Run it after a deliberate change of a control law (tests/test_replay.py then says to): the
stored logs were flown by the old law, so replaying them with the new one diverges.

How the logs are made
---------------------
By default with :func:`record_flight_in_process`: the real plant state machine
(:class:`sim.plant.PlantServer`, lockstep, the plant link's real packets) and the real
vehicle state machine, joined by this module's copy of the companion's control step
(``hexlink.companion.Companion._control_step``: one answer per plant time, a rebuild at
every plan epoch), with no sockets and a wall clock that is sim time. It writes the
companion's log layout exactly: every plant-link packet in (ODOMETRY +
HIL_STATE_QUATERNION per state, HEARTBEAT) and out (HIL_ACTUATOR_CONTROLS, HEARTBEAT), the
hexlink preamble first and a plan marker at every rebuild (:mod:`hexlink.log_preamble`),
stamped with plant time in microseconds. There is no GCS link (the companion logs none
without one). A few answers are "lost" on purpose, so the logs hold re-sent states and
re-sent answers, as lockstep logs over UDP do.

``--sitl`` records with ``hexlink sitl MISSION --lockstep --log FILE`` instead, once the
companion writes the preamble itself; the pair runs at the companion's fixed 250 Hz, so
those files are about four times larger.

Deterministic: lockstep, no randomness (the plant's random ``reset_counter`` is fixed), the
same inputs give byte-identical files; ``--check`` regenerates into a temporary folder and
compares.

Sizes: 50 Hz control (the preamble records the rate; the controllers fly these missions
the same at 50 and 250 Hz) keeps 10-12 s flights under 300 KB.
"""

from __future__ import annotations

import argparse
import filecmp
import json
import math
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hexlink.airframe import Airframe, OmniHexParams, load_airframe
from hexlink.cli_support import console_command
from hexlink.controllers import control_step, make_controller, with_params
from hexlink.flight_plan import FlightPlan, PlanKind
from hexlink.geometry import ned_to_geodetic
from hexlink.link import MessageLayout, Packet, frame_size, mavlink
from hexlink.log_preamble import params_marker_messages, plan_marker_messages, preamble_messages
from hexlink.metrics import polyline_distance, summarize_offsets
from hexlink.mission.files import save_mission
from hexlink.mission.items import (
    MAV_CMD_NAV_WAYPOINT,
    MAV_CMD_WAYPOINT_USER_1,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    Mission,
    MissionItem,
)
from hexlink.params import Params
from hexlink.plant_link import normalized_controls, state_from_odometry
from hexlink.state import VehicleState
from hexlink.tlog import TlogWriter
from hexlink.vehicle import Vehicle

__all__ = [
    "DATA",
    "GOLDEN_FLIGHTS",
    "FlightSummary",
    "GoldenFlight",
    "expected_record",
    "main",
    "pose_mission",
    "record_flight_in_process",
    "record_flight_sitl",
    "write_golden",
]

DATA = Path(__file__).resolve().parent / "data"
HOME = (47.397742, 8.545594, 488.0)  # PX4 SITL's default home, as the plant's
_ODOMETRY_ID = mavlink.MAVLINK_MSG_ID_ODOMETRY
_ODOMETRY = MessageLayout(mavlink.MAVLink_odometry_message)
_CONTROLS = MessageLayout(mavlink.MAVLink_hil_actuator_controls_message)
_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_LOCKSTEP = mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
_ZERO_CONTROLS = (0.0,) * 16
_TICK_US = 20_000  # the companion's vehicle.tick period (50 Hz of its clock)
_PLANT_ADDRESS = ("127.0.0.1", 4560)
_COMPANION_ADDRESS = ("127.0.0.1", 40000)
_SAMPLE_RATE_HZ = 50.0  # offset samples, as sim.closed_loop and hexlink report take them


# --------------------------------------------------------------------------------------
# Missions


def pose_mission(poses: Sequence[tuple], *, command: int = MAV_CMD_NAV_WAYPOINT,
                 home: tuple[float, float, float] = HOME) -> Mission:
    """A mission in frame 3 (global, altitude relative to home) from NED poses.

    Each pose is ``(north, east, down, hold_s, roll_deg, pitch_deg, yaw_deg)``, the last
    four optional (NaN yaw: keep the heading); roll and pitch go in params 2, 3 of attitude
    waypoints (command 31000) only.
    """
    items = []
    for pose in poses:
        defaults = (0.0, 0.0, 0.0, math.nan)[len(pose) - 3:]
        n, e, d, hold, roll, pitch, yaw = (tuple(pose) + defaults)[:7]
        lat, lon, alt = ned_to_geodetic(n, e, d, home)
        p2, p3 = (roll, pitch) if command == MAV_CMD_WAYPOINT_USER_1 else (0.0, 0.0)
        items.append(MissionItem(command, MAV_FRAME_GLOBAL_RELATIVE_ALT, lat, lon, alt - home[2],
                                 float(hold), float(p2), float(p3), float(yaw)))
    return Mission(tuple(items), home)


# --------------------------------------------------------------------------------------
# The in-process recorder


@dataclass
class FlightSummary:
    """What the recorder saw of its own flight (the flight's own figures)."""

    status: str = "timeout"
    steps: int = 0  # answers to distinct state times (the replay's steps)
    resent_answers: int = 0
    rebuilds: int = 0
    gains_changes: int = 0
    flight_time_s: float | None = None
    offset_m: dict | None = None
    sim_time_s: float = 0.0

    def as_dict(self) -> dict:
        return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in self.__dict__.items()}


@dataclass
class _Track:
    """Samples for the flight's own offset (sim.closed_loop's way: first motion to done)."""

    time_s: list[float] = field(default_factory=list)
    position: list[tuple[float, float, float]] = field(default_factory=list)
    route_vertices: tuple | None = None
    start: VehicleState | None = None
    first_motion_s: float | None = None
    done_s: float | None = None

    def add(self, state: VehicleState, omni: bool) -> None:
        self.time_s.append(state.time_s)
        self.position.append(state.position_ned_m)
        if self.first_motion_s is None and self._moved(state, omni):
            self.first_motion_s = state.time_s

    def _moved(self, s: VehicleState, omni: bool) -> bool:
        if not omni:
            return sum(abs(v) for v in s.velocity_ned_mps) > 1e-3
        a = self.start
        return (sum(abs(s.position_ned_m[k] - a.position_ned_m[k]) for k in range(3))
                + sum(abs(s.quaternion[k] - a.quaternion[k]) for k in range(4))) > 1e-3

    def offset(self) -> dict | None:
        start, end = self.first_motion_s, self.done_s
        if start is None or end is None or end <= start or self.route_vertices is None:
            return None
        times, positions = np.asarray(self.time_s), np.asarray(self.position)
        sample_t = np.arange(start, end + 1e-9, 1.0 / _SAMPLE_RATE_HZ)
        sampled = np.column_stack([np.interp(sample_t, times, positions[:, k]) for k in range(3)])
        summary = summarize_offsets(polyline_distance(sampled, np.asarray(self.route_vertices)))
        return {k: round(v, 6) for k, v in summary.as_dict().items()}


class _RecordingCompanion:
    """The companion's plant-side loop, sans sockets, writing the companion's log.

    Mirrors ``hexlink.companion.Companion``: ``_on_state`` (log the datagram, hooks, control
    step), ``_control_step`` (rebuild at a new plan epoch, step, answer stamped with the
    state's time, ``vehicle.observe``, tick at 50 Hz) and ``_on_resent_state`` (the same
    answer again). Where the companion will write the preamble and markers, so does this.
    """

    def __init__(self, log: TlogWriter, airframe: Airframe, airframe_name: str,
                 controller_name: str, vehicle, control_period_s: float):
        self.log = log
        self.airframe = airframe
        self.airframe_name = airframe_name
        self.controller_name = controller_name
        self.vehicle = vehicle
        self.params: Params = vehicle.params
        self.control_period_s = control_period_s
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.controller = None
        self.memory = None
        self.built_epoch: int | None = None
        self.built_params_version = self.params.version
        self.answered_us = -1
        self.answer: bytes | None = None
        self.now_us = 0
        self.last_tick_us = -_TICK_US
        self.summary = FlightSummary()
        self.last_info = None
        self.last_plan: FlightPlan | None = None
        self.last_state: VehicleState | None = None
        self.preamble_key: tuple | None = None
        self._thrust_max = airframe.thrust_max_n
        self._control_min = airframe.thrust_min_n / airframe.thrust_max_n

    # -- the companion's log: raw packets at its clock ----------------------------------

    def write(self, data: bytes) -> None:
        self.log.write(data, self.now_us)

    def write_messages(self, messages) -> None:
        for msg in messages:
            self.log.write(msg, self.now_us)

    def pack(self, msg) -> bytes:
        data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        return data

    def heartbeat(self) -> bytes:
        data = self.pack(self.mav.heartbeat_encode(
            mavlink.MAV_TYPE_HEXAROTOR, mavlink.MAV_AUTOPILOT_PX4,
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0, mavlink.MAV_STATE_ACTIVE))
        self.write(data)
        return data

    # -- a datagram from the plant -------------------------------------------------------

    def on_datagram(self, datagram: bytes,
                    on_state: Callable[[VehicleState, float], None]) -> bytes | None:
        """Log the datagram's packets; the answer to send back (None: nothing to answer)."""
        raws = _split(datagram)
        fields = None
        for raw in raws:
            if _msgid(raw) == _ODOMETRY_ID:
                fields = _ODOMETRY.unpack(raw)
        state = None if fields is None else state_from_odometry(fields)
        if state is None:
            for raw in raws:
                self.write(raw)
            return None
        if fields[0] == self.answered_us:  # a re-sent state: the very same answer again
            for raw in raws:
                self.write(raw)
            self.summary.resent_answers += 1
            self.write(self.answer)
            return self.answer
        self.now_us = fields[0]  # the companion's clock: plant time
        for raw in raws:
            self.write(raw)
        on_state(state, self.now_us / 1e6)
        return self.control_step(fields[0], state)

    def control_step(self, time_us: int, state: VehicleState) -> bytes:
        plan = self.vehicle.plan
        if plan.epoch != self.built_epoch:
            self.rebuild(plan, state)
        elif self.params.version != self.built_params_version:
            self.regain()
        thrusts, self.memory, info, progress, flying = control_step(self.controller, self.memory, plan, state)
        controls = normalized_controls(thrusts, self.airframe) + list(_ZERO_CONTROLS[:10]) if flying else _ZERO_CONTROLS
        self.answer = _CONTROLS.pack(self.mav.seq, 1, 1, time_us, _LOCKSTEP, *controls,
                                     _ARMED if flying else 0)
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        self.answered_us = time_us
        self.summary.steps += 1
        self.write(self.answer)
        self.vehicle.observe(state, thrusts, progress, self.now_us / 1e6)  # no GCS link: dropped
        if self.now_us - self.last_tick_us >= _TICK_US:
            self.last_tick_us = self.now_us
            self.vehicle.tick(self.now_us / 1e6)
        self.last_info, self.last_plan, self.last_state = info, plan, state
        return self.answer

    def rebuild(self, plan: FlightPlan, state: VehicleState) -> None:
        """The companion's ``_rebuild``, plus what it must log: the preamble again if the
        mission or the parameters changed since the last one, then the plan marker."""
        self.built_epoch = plan.epoch
        self.built_params_version = self.params.version
        self.summary.rebuilds += 1
        self.write_preamble()
        self.write_messages(plan_marker_messages(plan, state.position_ned_m))
        if not plan.armed or plan.kind == PlanKind.IDLE:
            self.controller = self.memory = None
            return
        self.controller = make_controller(self.airframe, self.controller_name, state.position_ned_m,
                                          plan.waypoints, self.control_period_s, self.params)
        self.memory = self.controller.initial_memory(state)

    def regain(self) -> None:
        """Gains changed in flight (vehicle.py): same route and memory, new gains."""
        self.built_params_version = self.params.version
        self.summary.gains_changes += 1
        self.write_messages(params_marker_messages(self.params))
        self.preamble_key = self._preamble_key()  # the marker holds every PARAM_VALUE
        if self.controller is not None:
            self.controller = with_params(self.controller, self.params)

    def write_preamble(self, force: bool = False) -> None:
        """The preamble, at log open (``force``) and whenever what it says has changed."""
        key = self._preamble_key()
        if force or key != self.preamble_key:
            self.preamble_key = key
            self.write_messages(preamble_messages(
                self.airframe_name, self.controller_name, self.params, self.vehicle.mission,
                self.vehicle.home, self.control_period_s))

    def _preamble_key(self) -> tuple:
        # repr, not ==: mission items hold NaN params, and NaN != NaN.
        return (self.params.version, repr(self.vehicle.mission), tuple(self.vehicle.home))


def _split(datagram: bytes) -> list[bytes]:
    """The packets of a datagram (the plant sends ODOMETRY + HIL_STATE_QUATERNION in one)."""
    out, i = [], 0
    while i < len(datagram):
        size = frame_size(datagram, i)
        if not size:
            raise ValueError("the plant sent bytes that are not a MAVLink packet")
        out.append(datagram[i:i + size])
        i += size
    return out


def _msgid(raw: bytes) -> int:
    return raw[7] | raw[8] << 8 | raw[9] << 16 if raw[0] == 0xFD else raw[5]


def _packets(data: bytes) -> list[Packet]:
    return [Packet(_msgid(raw), raw[5], raw[6], raw, None) for raw in _split(data)]


class _MissionStart:
    """``on_state`` hook of ``hexlink sitl MISSION``: arm and start at the first state."""

    def __init__(self, vehicle):
        self.vehicle = vehicle
        self.started = False

    def __call__(self, state: VehicleState, now_s: float) -> None:
        if self.started:
            return
        self.vehicle.observe(state, [0.0] * 6, None, now_s)
        refusal = self.vehicle.arm(now_s) or self.vehicle.start_mission(now_s)
        if refusal:
            raise RuntimeError(f"the vehicle refused the mission: {refusal}")
        self.started = True


def record_flight_in_process(
    path: str | Path,
    airframe_name: str,
    controller_name: str,
    mission: Mission,
    *,
    control_rate_hz: float = 50.0,
    hold_after_s: float = 4.0,
    max_time_s: float = 30.0,
    lose_answer_every: int = 0,
    param_changes: Sequence[tuple[float, str, float]] = (),
) -> FlightSummary:
    """Fly ``mission`` with the real plant and vehicle state machines in this process and
    write the companion's log of it to ``path`` (see the module docstring).

    Parameters
    ----------
    path : the ``.tlog`` to write (replaced).
    airframe_name, controller_name : as for ``hexlink sitl``.
    mission : flown from landed at home, started at the first state (t = 0).
    control_rate_hz : Hz, a whole number of 1 kHz physics steps per period.
    hold_after_s : s, flight kept on after the mission completes (the vehicle's hold).
    max_time_s : s of sim time, at most.
    lose_answer_every : every N-th answer is lost once (0: none), so the plant re-sends
        its state and the companion its answer, both logged twice.
    param_changes : ``(time_s, name, value)``: a ground station's PARAM_SET at that time
        (the gains change in flight, route and memory kept).

    Returns
    -------
    FlightSummary, the flight's own figures.
    """
    from sim.plant import PlantServer

    airframe = load_airframe(airframe_name)
    period = 1.0 / control_rate_hz
    vehicle = Vehicle(airframe.kind, tuple(mission.home))
    vehicle.load_mission(mission)
    plant = PlantServer(airframe, lockstep=True, control_period_s=period, home=mission.home,
                        say=lambda _line: None)
    plant.reset_counter = 0  # drawn at random per plant process: fixed, for identical files
    omni = isinstance(airframe, OmniHexParams)
    track = _Track()
    changes = sorted(param_changes)
    with TlogWriter(path) as log:
        companion = _RecordingCompanion(log, airframe, airframe_name, controller_name, vehicle,
                                        period)
        companion.write_preamble(force=True)  # when the log opens
        outbox = plant.handle(_packets(companion.heartbeat()), _COMPANION_ADDRESS, 0.0)
        starter = _MissionStart(vehicle)
        next_heartbeat_s = 1.0
        lost_at_step = -1
        while outbox:
            answer = companion.on_datagram(outbox.pop(0)[0], starter)
            if answer is None:
                continue
            wall = t = companion.now_us / 1e6  # the wall clock is sim time: deterministic
            while changes and changes[0][0] <= t:  # a PARAM_SET between two steps
                _, name, value = changes.pop(0)
                companion.params.set(name, value)
            _observe(track, companion, omni)
            if _finished(track, t, hold_after_s, max_time_s):
                break
            if t >= next_heartbeat_s:  # the companion's 1 Hz HEARTBEAT to the plant
                next_heartbeat_s += 1.0
                outbox += plant.handle(_packets(companion.heartbeat()), _COMPANION_ADDRESS, wall)
            steps = companion.summary.steps
            if lose_answer_every and steps % lose_answer_every == 0 and steps != lost_at_step:
                lost_at_step = steps  # lost on the way: the plant re-sends after its timeout
                outbox += plant.poll(wall + plant.resend_s)
                continue
            outbox += plant.handle(_packets(answer), _COMPANION_ADDRESS, wall)
            outbox += plant.poll(wall)
    summary = companion.summary
    summary.sim_time_s = companion.now_us / 1e6
    summary.status = "completed" if track.done_s is not None else "timeout"
    if track.done_s is not None and track.first_motion_s is not None:
        summary.flight_time_s = track.done_s - track.first_motion_s
    summary.offset_m = track.offset()
    return summary


def _observe(track: _Track, companion: _RecordingCompanion, omni: bool) -> None:
    """The launcher's trace: the mission's route, first motion and arrival."""
    plan, info, state = companion.last_plan, companion.last_info, companion.last_state
    if info is None or plan is None or plan.kind != PlanKind.MISSION or track.done_s is not None:
        return
    if track.route_vertices is None:
        track.route_vertices = companion.controller.route.vertices
        track.start = state
    track.add(state, omni)
    if info.done:
        track.done_s = state.time_s


def _finished(track: _Track, t: float, hold_after_s: float, max_time_s: float) -> bool:
    if t >= max_time_s:
        return True
    return track.done_s is not None and t >= track.done_s + hold_after_s


# --------------------------------------------------------------------------------------
# The real pair


def record_flight_sitl(path: str | Path, airframe_name: str, controller_name: str,
                       mission: Mission, plan_path: str | Path) -> dict:
    """Fly ``mission`` with ``hexlink sitl MISSION --lockstep --log path`` (two processes);
    the pair's summary (``--json``). Logs have a preamble only once the companion writes it."""
    save_mission(mission, plan_path)
    command = [*console_command("hexlink", "hexlink.cli"), "sitl", str(plan_path), "--lockstep",
               "--log", str(path), "--airframe", airframe_name, "--controller", controller_name,
               "--json", "--gcs-port", "0"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300, check=False)
    if done.returncode not in (0, 1):
        raise RuntimeError(f"hexlink sitl failed ({done.returncode}): {done.stderr.strip()}")
    return json.loads(done.stdout.strip().splitlines()[-1])


# --------------------------------------------------------------------------------------
# The golden set


@dataclass(frozen=True)
class GoldenFlight:
    """One golden log: what is flown and how."""

    name: str
    airframe: str
    controller: str
    mission: Mission
    control_rate_hz: float = 50.0
    hold_after_s: float = 4.0
    lose_answer_every: int = 97

    @property
    def log(self) -> str:
        return f"{self.name}.tlog"

    @property
    def expected(self) -> str:
        return f"{self.name}.expected.json"


_HOP = pose_mission([(4.0, 0.0, -2.0), (8.0, 0.0, -2.0)])  # climb away, then level: 8 m
_POSE_STEP = pose_mission([(1.0, 0.0, -1.0, 1.0, 10.0, 0.0, 30.0)], command=MAV_CMD_WAYPOINT_USER_1)

GOLDEN_FLIGHTS = (
    GoldenFlight("planar_path_hop", "planar-hex", "path", _HOP),
    GoldenFlight("planar_lelkov_hop", "planar-hex", "lelkov", _HOP, hold_after_s=3.0),
    GoldenFlight("omni_lyapunov_step", "omni-hex", "lyapunov", _POSE_STEP),
)


def expected_record(flight: GoldenFlight, log_path: Path, summary: dict, made_with: str) -> dict:
    """The expected JSON of one golden log: its replay, its report and its own figures."""
    from hexlink.replay import replay
    from hexlink.report import make_report

    report = make_report(log_path)
    return {
        "log": flight.log,
        "made_with": made_with,
        "airframe": flight.airframe,
        "controller": flight.controller,
        "control_rate_hz": flight.control_rate_hz,
        "flight": summary,
        "replay": replay(log_path).as_dict(),
        "report": {k: report[k] for k in ("samples", "duration_s", "offset_m", "waypoints",
                                          "last_waypoint_reached", "source")},
    }


def write_golden(flight: GoldenFlight, folder: Path, *, sitl: bool = False) -> Path:
    """Record ``flight`` into ``folder`` (log, mission .plan, expected JSON)."""
    log_path = folder / flight.log
    plan_path = folder / f"{flight.name}.plan"
    if sitl:
        fresh = folder / f"{flight.name}.sitl.tlog"
        summary = record_flight_sitl(fresh, flight.airframe, flight.controller, flight.mission,
                                     plan_path)
        _require_preamble(fresh)
        fresh.replace(log_path)
        made_with = "hexlink sitl --lockstep --log (record_flight_sitl)"
    else:
        save_mission(flight.mission, plan_path)
        summary = record_flight_in_process(
            log_path, flight.airframe, flight.controller, flight.mission,
            control_rate_hz=flight.control_rate_hz, hold_after_s=flight.hold_after_s,
            lose_answer_every=flight.lose_answer_every).as_dict()
        made_with = "record_flight_in_process (tests/make_golden_logs.py)"
    record = expected_record(flight, log_path, summary, made_with)
    (folder / flight.expected).write_text(json.dumps(record, indent=2) + "\n")
    return log_path


def _require_preamble(path: Path) -> None:
    """Keep the golden logs as they are if the pair's log cannot be replayed."""
    from hexlink.log_preamble import NotAHexlinkLog, parse_preamble
    from hexlink.tlog import read_tlog

    try:
        parse_preamble(read_tlog(path, types=("STATUSTEXT", "PARAM_VALUE")), name=str(path))
    except NotAHexlinkLog:
        path.unlink()
        raise SystemExit("the companion does not write the hexlink preamble yet, so SITL logs "
                         "cannot be replayed; record without --sitl") from None


def _stale(folder: Path) -> list[str]:
    """Golden files that regenerating would change."""
    with tempfile.TemporaryDirectory() as tmp:
        fresh = Path(tmp)
        stale = []
        for flight in GOLDEN_FLIGHTS:
            write_golden(flight, fresh)
            for name in (flight.log, flight.expected, f"{flight.name}.plan"):
                old = folder / name
                if not old.exists() or not filecmp.cmp(old, fresh / name, shallow=False):
                    stale.append(name)
    return stale


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="only list the files that are stale")
    parser.add_argument("--sitl", action="store_true", help="record with the real SITL pair")
    parser.add_argument("--out", type=Path, default=DATA, help=f"folder (default {DATA})")
    args = parser.parse_args(argv)
    if args.check:
        stale = _stale(args.out)
        print("golden logs are up to date" if not stale else "stale: " + ", ".join(stale))
        return 1 if stale else 0
    args.out.mkdir(parents=True, exist_ok=True)
    for flight in GOLDEN_FLIGHTS:
        path = write_golden(flight, args.out, sitl=args.sitl)
        print(f"{path}: {path.stat().st_size / 1024:.0f} KB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
