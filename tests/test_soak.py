"""Soak (slow): half an hour of sim time at ``--speed 5`` (six minutes of wall time) of a
hover under random ground-station traffic, garbage and floods.

The companion runs in this process (:func:`sim.sitl.serve_sitl` in a thread, the plant in
its own, as ``hexlink bench`` runs it), so that its memory is this process's: the RSS
(``/proc/self/status``) may grow by less than 20 MB from the first minute of traffic to
the end. A ground station (:class:`hexlink.gcs_client.GcsClient`, pymavlink over real UDP)
takes off to 5 m and then, at random, reads and sets parameters (the values in force),
reads the whole list, uploads missions, changes modes (hold), asks for streams and for
messages, and sends garbage; now and then another process (:mod:`sim.flood`) floods the
port with 2,000 mixed datagrams in 0.2 s. No motor cut (the plant's stderr), no "Vehicle
state lost" and no plant silence, all along.

``HEXLINK_SOAK_SIM_S`` shortens it (sim seconds; 1800 by default): ``HEXLINK_SOAK_SIM_S=60
pytest -m slow tests/test_soak.py`` proves the machinery in about half a minute.
"""

from __future__ import annotations

import os
import random
import subprocess
import sys
import threading
import time

import pytest

from hexlink.airframe import PlanarHexParams
from hexlink.gcs_client import GcsClient
from hexlink.link import UdpEndpoint, free_udp_port, mavlink
from hexlink.mission.items import MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_RELATIVE_ALT, MissionItem
from sim.flood_figures import take_off
from sim.sitl import SitlOptions, serve_sitl

SIM_S = float(os.environ.get("HEXLINK_SOAK_SIM_S", "1800"))
SPEED = 5.0
MEMORY_GROWTH_BYTES = 20 * 1024 * 1024
HOME = (47.397742, 8.545594)


def _rss_bytes() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise AssertionError("no VmRSS in /proc/self/status")


def _wait(condition, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    tick = threading.Event()
    while not condition():
        assert time.monotonic() < deadline, f"timed out after {timeout_s:g} s waiting for {what}"
        tick.wait(0.02)


class _Traffic:
    """One random legitimate (or garbage) exchange at a time."""

    def __init__(self, gcs: GcsClient, rng: random.Random):
        self.gcs = gcs
        self.rng = rng
        self.junk = UdpEndpoint(("127.0.0.1", 0))
        self.names: list[str] = []
        self.uploads = True

    def close(self) -> None:
        self.junk.close()

    def param_value(self, name: str | None = None, timeout_s: float = 3.0):
        return self.gcs.receive(lambda m: m.get_type() == "PARAM_VALUE" and (name is None or m.param_id == name),
                                timeout_s)

    def one(self) -> str:
        gcs, rng = self.gcs, self.rng
        kind = rng.choice(["read", "set", "list", "upload", "mode", "stream", "request", "garbage"])
        if kind == "upload" and not self.uploads:
            kind = "garbage"
        if kind == "read" and self.names:
            name = rng.choice(self.names)
            gcs.send(mavlink.MAVLink_param_request_read_message(1, 1, name.encode(), -1))
            assert self.param_value(name) is not None, f"no PARAM_VALUE for {name}"
        elif kind == "set" and self.names:
            name = rng.choice(["MIS_TAKEOFF_ALT", "NAV_ACC_RAD", "PATH_CRUISE"])
            gcs.send(mavlink.MAVLink_param_request_read_message(1, 1, name.encode(), -1))
            value = self.param_value(name)
            assert value is not None
            gcs.send(mavlink.MAVLink_param_set_message(1, 1, name.encode(), value.param_value,
                                                       mavlink.MAV_PARAM_TYPE_REAL32))
            assert self.param_value(name) is not None
        elif kind in ("list", "read", "set"):
            gcs.send(mavlink.MAVLink_param_request_list_message(1, 1))
            seen: dict[int, str] = {}
            count = [None]

            def complete(msg) -> bool:
                if msg.get_type() == "PARAM_VALUE":
                    seen[msg.param_index] = msg.param_id
                    count[0] = msg.param_count
                return count[0] is not None and len(seen) == count[0]

            assert gcs.receive(complete, 10.0) is not None, f"the list stopped at {len(seen)} of {count[0]}"
            self.names = [seen[k] for k in sorted(seen)]
        elif kind == "upload":
            n = rng.randrange(2, 30)
            items = [MissionItem(MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_RELATIVE_ALT, HOME[0] + 1e-5 * k,
                                 HOME[1] + 1e-5 * (k % 7), 5.0) for k in range(n)]
            gcs.upload_mission(items)
        elif kind == "mode":
            result, reason = gcs.set_mode(3)  # AUTO.LOITER: the hover goes on
            assert result == mavlink.MAV_RESULT_ACCEPTED, reason
        elif kind == "stream":
            interval = rng.choice([20_000, 100_000, 0])
            result, _ = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                                    (mavlink.MAVLINK_MSG_ID_ATTITUDE, interval))
            assert result == mavlink.MAV_RESULT_ACCEPTED
        elif kind == "request":
            msg_id = rng.choice([mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, mavlink.MAVLINK_MSG_ID_HOME_POSITION])
            result, _ = gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, (msg_id,))
            assert result == mavlink.MAV_RESULT_ACCEPTED
        else:
            for _ in range(rng.randrange(1, 50)):
                size = rng.randrange(1, 300)
                self.junk.send_bytes(bytes(rng.randrange(256) for _ in range(size)), gcs.address)
        gcs.receive(lambda m: False, 0.02)  # keep reading: its STATUSTEXTs are what we check
        return kind


def _flood(port: int, seed: int) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "sim.flood", "--to", f"127.0.0.1:{port}", "--count", "2000",
                             "--duration", "0.2", "--seed", str(seed)],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


@pytest.mark.slow
def test_a_soak_of_random_traffic_garbage_and_floods_in_a_hover():
    port = free_udp_port()
    plant_lines: list[str] = []
    said: list[str] = []
    box: dict = {}
    stop = threading.Event()
    errors: list[BaseException] = []

    def on_loop(loop) -> None:
        say = loop.core.say

        def both(line: str) -> None:
            said.append(line)
            say(line)

        loop.core.say = both
        box["loop"] = loop

    def serve() -> None:
        try:
            serve_sitl(PlanarHexParams(), "planar-hex", "path",
                       SitlOptions(lockstep=False, speed=SPEED, gcs_port=port, plant_lines=plant_lines.append),
                       stop.is_set, on_loop=on_loop)
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    server = threading.Thread(target=serve, name="soak-sitl", daemon=True)
    server.start()
    rng = random.Random(20240611)
    floods: list[subprocess.Popen] = []
    try:
        _wait(lambda: "loop" in box or errors, 30.0, "the SITL pair")
        assert not errors, errors
        core = box["loop"].core
        with GcsClient(("127.0.0.1", port)) as gcs:
            gcs.connect(timeout_s=30.0)
            take_off(gcs)
            _wait(lambda: core.last_state is not None and core.last_state.position_ned_m[2] < -4.9, 60.0,
                  "the climb to 5 m")
            traffic = _Traffic(gcs, rng)
            try:
                start_s = core.now_s
                warm_s = start_s + min(60.0, SIM_S / 4)
                rss0 = None
                next_flood_s = start_s + min(30.0, SIM_S / 3)
                kinds: dict[str, int] = {}
                while core.now_s < start_s + SIM_S:
                    assert not errors, errors
                    if floods and floods[-1].poll() is None:
                        # A flood's MISSION_REQUEST_LIST would cancel an upload under way (as a
                        # second station's transfer does): the rest goes on meanwhile.
                        traffic.uploads = False
                    else:
                        traffic.uploads = True
                    kind = traffic.one()
                    kinds[kind] = kinds.get(kind, 0) + 1
                    if rss0 is None and core.now_s >= warm_s:
                        rss0 = _rss_bytes()
                    if core.now_s >= next_flood_s:
                        floods.append(_flood(port, len(floods)))
                        next_flood_s = core.now_s + rng.uniform(60.0, 180.0)
                for process in floods:
                    process.wait(timeout=60.0)
                gcs.receive(lambda m: False, 0.5)
                rss1 = _rss_bytes()
            finally:
                traffic.close()
        texts = gcs.statustexts
        assert not [line for line in plant_lines if "motors cut" in line], plant_lines[-5:]
        assert not [t for t in texts if "Vehicle state lost" in t], texts[-5:]
        assert not [line for line in said if "no state from the plant" in line], said[-5:]
        assert floods and core.gcs_flood_messages > 0, "a flood came and was counted"
        assert set(kinds) >= {"upload", "mode", "stream", "request", "garbage"}, kinds
        assert rss0 is not None and rss1 - rss0 < MEMORY_GROWTH_BYTES, (rss0, rss1)
    finally:
        for process in floods:
            if process.poll() is None:
                process.kill()
                process.wait(timeout=10.0)
        stop.set()
        server.join(timeout=15.0)
