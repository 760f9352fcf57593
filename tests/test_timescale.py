"""Time as ground stations see it (README, "Time"): ground-station timers on the wall clock,
the flight on sim time, and paced lockstep.

* ``--speed 5``: COM_DL_LOSS_T = 3 s is 3 s of real silence from the ground station (on sim
  time it was 0.6 s), measured with a real pymavlink peer over UDP.
* Unpaced lockstep: a 1 Hz ground-station HEARTBEAT is never link loss, though the sim
  time between two of them is several times COM_DL_LOSS_T; once it stops, link loss comes
  after COM_DL_LOSS_T of real silence.
* Streams keep the rate asked for, in wall time, at any speed.
* ``--lockstep --speed F``: the plant holds each state until F times real time allows, and
  the flight is the unpaced one, bit for bit.
"""

from __future__ import annotations

import json
import subprocess
import time

import pytest
from sitl_helpers import MISSIONS, Process, free_udp_port, hexlink_command

from hexlink.airframe import PlanarHexParams
from hexlink.link import MessageLayout, UdpEndpoint, mavlink
from sim.plant import PlantServer

PLANAR = str(MISSIONS / "seed000_test1.plan")


class _Station:
    """A ground station (pymavlink over real UDP): HEARTBEATs when told, everything it
    receives kept with its wall arrival time."""

    def __init__(self, port: int):
        self.endpoint = UdpEndpoint(("127.0.0.1", 0), src_system=255, src_component=190)
        self.target = ("127.0.0.1", port)
        self.seen: list[tuple[float, object]] = []  # (wall s, message)
        self.last_heartbeat_wall: float | None = None

    def heartbeat(self) -> None:
        self.endpoint.send(self.endpoint.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                                              0, 0, 0), self.target)
        self.last_heartbeat_wall = time.monotonic()

    def set_param(self, name: str, value: float) -> None:
        self.endpoint.send(self.endpoint.mav.param_set_encode(1, 1, name.encode(), value,
                                                              mavlink.MAV_PARAM_TYPE_REAL32), self.target)

    def serve(self, until, timeout_s: float, what: str, heartbeat_every_s: float | None = None):
        """Receive until ``until(wall, msg)`` holds for a message (returned as (wall, msg)),
        sending HEARTBEATs every ``heartbeat_every_s`` meanwhile (None: none); fail at the deadline."""
        deadline = time.monotonic() + timeout_s
        next_beat = time.monotonic()
        while True:
            now = time.monotonic()
            if now > deadline:
                raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
            if heartbeat_every_s is not None and now >= next_beat:
                self.heartbeat()
                next_beat = now + heartbeat_every_s
            wait = min(0.05, deadline - now)
            if heartbeat_every_s is not None:
                wait = max(0.0, min(wait, next_beat - now))
            got = self.endpoint.receive(wait)
            if got is None:
                continue
            arrived = time.monotonic()
            for packet in got[0]:
                msg = packet.msg
                if msg is None:
                    continue
                self.seen.append((arrived, msg))
                if until(arrived, msg):
                    return arrived, msg

    def lost_texts(self) -> list[str]:
        return [m.text for _, m in self.seen if m.get_type() == "STATUSTEXT" and "GCS link lost" in m.text]

    def close(self) -> None:
        self.endpoint.close()


def _param_is(name: str, value: float):
    return lambda wall, m: m.get_type() == "PARAM_VALUE" and m.param_id == name and m.param_value == value


def _is_link_lost(wall, m) -> bool:
    return m.get_type() == "STATUSTEXT" and "GCS link lost" in m.text


def _sim_s(m) -> float | None:
    """The vehicle's sim time a message is stamped with (s), if it carries one."""
    boot_ms = getattr(m, "time_boot_ms", None)
    return None if boot_ms is None else boot_ms / 1000.0


def _serve_sitl(*options: str):
    port = free_udp_port()
    process = Process(hexlink_command("sitl", "--gcs-port", str(port), "--no-gcs-push", *options))
    process.wait_line(r"ground stations on", 30.0)
    return process, _Station(port)


def _silence_until_link_loss(station: _Station, timeout_s: float) -> tuple[float, float]:
    """Stop the HEARTBEATs; (wall s of silence until the link-loss STATUSTEXT, sim s of it)."""
    station.heartbeat()
    silent_from = station.last_heartbeat_wall
    sim_from = _latest_sim_s(station)
    arrived, _ = station.serve(_is_link_lost, timeout_s, "the link-loss STATUSTEXT")
    sim_to = max(s for _, m in station.seen if (s := _sim_s(m)) is not None)
    return arrived - silent_from, sim_to - sim_from


def _latest_sim_s(station: _Station) -> float:
    station.serve(lambda wall, m: _sim_s(m) is not None, 10.0, "a message stamped with time_boot_ms")
    return max(s for _, m in station.seen if (s := _sim_s(m)) is not None)


def test_link_loss_at_speed_5_takes_com_dl_loss_t_of_real_silence():
    loss_s = 3.0
    process, station = _serve_sitl("--speed", "5")
    with process:
        try:
            station.set_param("COM_DL_LOSS_T", loss_s)
            station.serve(_param_is("COM_DL_LOSS_T", loss_s), 20.0, "COM_DL_LOSS_T set", heartbeat_every_s=0.5)
            station.serve(lambda wall, m: wall > station.seen[0][0] + 1.0, 10.0, "a second of HEARTBEATs",
                          heartbeat_every_s=0.5)
            assert station.lost_texts() == []
            silence_s, sim_s = _silence_until_link_loss(station, 20.0)
        finally:
            station.close()
    # Real seconds, as the ground station counts them (the tick is 20 ms; the margin is for
    # a loaded machine's scheduling)...
    assert loss_s <= silence_s < loss_s + 1.5, silence_s
    assert station.lost_texts() == [f"GCS link lost for {loss_s:.0f} s: continuing"]
    # ... while the sim ran on at up to five times that (it was 0.6 s of silence on sim
    # time). A machine too loaded to run the sim faster than twice real time cannot show
    # the difference between the two clocks.
    if sim_s <= 2.0 * loss_s:
        pytest.skip(f"the sim ran only {sim_s:.1f} s in {silence_s:.1f} s of silence: too loaded to tell the clocks apart")


def test_in_lockstep_a_1_hz_heartbeat_never_looks_like_link_loss():
    loss_s = 2.0
    process, station = _serve_sitl("--lockstep")
    with process:
        try:
            station.set_param("COM_DL_LOSS_T", loss_s)
            station.serve(_param_is("COM_DL_LOSS_T", loss_s), 20.0, "COM_DL_LOSS_T set", heartbeat_every_s=1.0)
            # 1 Hz HEARTBEATs until 15 COM_DL_LOSS_T of sim time have gone by.
            start = _latest_sim_s(station)
            began = time.monotonic()

            def far_enough(wall, m) -> bool:
                s = _sim_s(m)
                return s is not None and s - start > 15.0 * loss_s

            station.serve(far_enough, 120.0, f"{15 * loss_s:g} s of sim time", heartbeat_every_s=1.0)
            elapsed_wall = time.monotonic() - began
            sim_gap = _latest_sim_s(station) - start
            assert station.lost_texts() == [], station.lost_texts()
            silence_s, _ = _silence_until_link_loss(station, 30.0)
        finally:
            station.close()
    # The test can only fail when, between two HEARTBEATs, the sim ran further than
    # COM_DL_LOSS_T (lockstep runs several times real time on an idle machine), which on
    # sim time would be link loss. A machine too loaded for that proves nothing either way.
    if sim_gap / max(elapsed_wall, 1e-9) <= loss_s:
        pytest.skip(f"lockstep ran at {sim_gap / elapsed_wall:.1f}x real time, not the {loss_s:g}x this test needs")
    assert loss_s <= silence_s < loss_s + 1.5, silence_s


def test_streams_keep_the_rate_asked_for_in_wall_time_at_speed_5():
    process, station = _serve_sitl("--speed", "5")
    with process:
        try:
            station.serve(lambda wall, m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1, 20.0,
                          "the vehicle's HEARTBEAT", heartbeat_every_s=0.5)
            first = len(station.seen)
            station.serve(lambda wall, m: wall - station.seen[first][0] > 4.0, 20.0, "4 s of telemetry",
                          heartbeat_every_s=0.5)
        finally:
            station.close()
    window = station.seen[first:]
    span = window[-1][0] - window[0][0]
    beats = [w for w, m in window if m.get_type() == "HEARTBEAT"]
    sim_span = max(s for _, m in window if (s := _sim_s(m)) is not None) - min(
        s for _, m in window if (s := _sim_s(m)) is not None)
    # HEARTBEAT is a 1 Hz stream: about one a wall second (on sim time: five).
    assert span / 1.6 <= len(beats) <= span + 2, (len(beats), span)
    # ... while the sim ran at up to five times wall time; a machine too loaded to run it at
    # three times cannot show that the rates follow the wall clock rather than the sim's.
    if sim_span <= 3.0 * span:
        pytest.skip(f"the sim ran {sim_span:.1f} s in {span:.1f} wall seconds: too loaded to tell the clocks apart")


# --- paced lockstep ----------------------------------------------------------------------------

_CONTROLS = MessageLayout(mavlink.MAVLink_hil_actuator_controls_message)
_COMPANION = ("127.0.0.1", 40001)


def test_paced_lockstep_holds_each_state_until_its_wall_time():
    """Sans-IO: at pace 2 the state at t goes out at t / 2 s after the first, not before,
    and is never re-sent while it is held."""
    rx = UdpEndpoint()  # parse only
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    hover = PlanarHexParams().hover_thrust_n / 25.0

    def controls(stamp):
        c = [hover] * 6 + [0.0] * 10
        return rx.parse(_CONTROLS.pack(0, 1, 1, stamp, 1, *c, 128), _COMPANION)

    try:
        plant = PlantServer(PlanarHexParams(), lockstep=True, pace=2.0, say=lambda _: None)
        assert len(plant.handle(rx.parse(mav.heartbeat_encode(13, 12, 0, 0, 0).pack(mav), _COMPANION),
                                _COMPANION, 0.0)) == 1  # t = 0 at once
        assert plant.handle(controls(0), _COMPANION, 0.0001) == []  # t = 4 ms is due at wall 2 ms
        assert plant.steps == 4  # integrated at once: only the sending waits
        [(beat, _)] = plant.poll(0.0001)  # the pairing's first HEARTBEAT, and no state
        assert [p.msgid for p in rx.parse(beat, ("127.0.0.1", 1))] == [mavlink.MAVLINK_MSG_ID_HEARTBEAT]
        assert plant.next_wakeup(0.0001) == pytest.approx(0.002)
        assert plant.poll(0.0019) == []  # not yet, and no re-send of the old one meanwhile
        [(data, address)] = plant.poll(0.002)
        assert address == _COMPANION and plant.counters.resends == 0
        [odometry] = [p for p in rx.parse(data, ("127.0.0.1", 1)) if p.msgid == mavlink.MAVLINK_MSG_ID_ODOMETRY]
        assert mavlink.MAVLink(None).decode(bytearray(odometry.raw)).time_usec == 4000
        # A pair slower than the pace is not held: the state goes out at once.
        assert len(plant.handle(controls(4000), _COMPANION, 0.010)) == 1
    finally:
        rx.close()


def _fly(*options: str) -> dict:
    proc = subprocess.run(hexlink_command("sitl", PLANAR, "--gcs-port", "0", "--no-gcs-push", "--json", *options),
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_lockstep_speed_paces_the_same_flight():
    paced = _fly("--lockstep", "--speed", "2")
    unpaced = _fly("--lockstep")
    assert paced["realtime_factor"] <= 2.05, paced["realtime_factor"]  # never faster than the pace
    for key in ("status", "flight_time_s", "offset_m", "thrust_n", "waypoints_reached"):
        assert paced[key] == unpaced[key], key
