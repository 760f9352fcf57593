"""Several vehicles on one machine (hexlink.instances): the port scheme, system ids, homes,
``hexlink sitl --count``, and bad ``--instance`` / ``--home`` / ``--count`` values as one
sentence (exit 2).

The port scheme is PX4's ``px4 -i N`` (``init.d-posix/rcS``, ``px4-rc.mavlink``,
``px4-rc.simulator``): system id N + 1, the simulator port 4560 + N, the API link's port
14580 + N; QGroundControl's 14550 is every instance's push port.
"""

from __future__ import annotations

import json
import re
import socket
import subprocess

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from input_checks import refusal
from sitl_helpers import MISSIONS, Probe, Process, free_udp_port, hexlink_command, hexsim_command

import hexlink.cli
import sim.cli
from hexlink import instances
from hexlink.geometry import geodetic_to_ned
from hexlink.link import mavlink
from hexlink.vehicle import DEFAULT_HOME

PLANAR = str(MISSIONS / "seed000_test1.plan")


def test_the_port_scheme_is_px4s():
    assert [instances.system_id(n) for n in (0, 1, 7)] == [1, 2, 8]
    assert [instances.gcs_port(n) for n in (0, 1, 7)] == [14580, 14581, 14587]
    assert [instances.plant_port(n) for n in (0, 1, 7)] == [4560, 4561, 4567]
    assert instances.DEFAULT_HOME == DEFAULT_HOME
    assert instances.instance_home(0) == DEFAULT_HOME


@pytest.mark.parametrize("n", [1, 2, 5])
def test_instance_homes_stand_five_metres_apart_to_the_east(n):
    north, east, down = geodetic_to_ned(*instances.instance_home(n), DEFAULT_HOME)
    assert (north, east) == pytest.approx((0.0, 5.0 * n), abs=1e-6)
    assert instances.instance_home(n)[2] == DEFAULT_HOME[2]
    assert abs(down) < 1e-4  # the same ground (the curvature over 25 m: micrometres)


def _free_consecutive_udp_ports(count: int) -> int:
    """A first port P with P .. P + count - 1 free now (bound and released)."""
    for _ in range(50):
        base = free_udp_port()
        sockets = []
        try:
            for k in range(count):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                sockets.append(s)
                s.bind(("127.0.0.1", base + k))
            return base
        except OSError:
            continue
        finally:
            for s in sockets:
                s.close()
    raise AssertionError("no run of free UDP ports found")


def _heartbeat_from(probe: Probe, system: int, timeout_s: float):
    return probe.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == system
                          and m.type != mavlink.MAV_TYPE_GCS, timeout_s, f"a HEARTBEAT from system {system}")


def test_sitl_instance_speaks_as_system_n_plus_1_from_its_home():
    port = free_udp_port()
    with Process(hexlink_command("sitl", "--instance", "4", "--gcs-port", str(port), "--no-gcs-push",
                                 "--speed", "2")) as sitl:
        line = sitl.wait_line(r"ground stations on", 30.0)
        assert "instance 4 (system 5)" in line, line
        with Probe(("127.0.0.1", port)) as probe:
            _heartbeat_from(probe, 5, 20.0)
            home = probe.wait_for(lambda m: m.get_type() == "HOME_POSITION", 20.0, "HOME_POSITION")
            assert home.get_srcSystem() == 5
    lat, lon, _ = instances.instance_home(4)
    assert (home.latitude, home.longitude) == (round(lat * 1e7), round(lon * 1e7))


def test_plant_and_companion_instances_find_each_other_on_4560_plus_n():
    """hexsim plant --instance N listens on 4560 + N with system id N + 1, and hexlink
    companion --instance N finds it there by default (no --plant)."""
    instance = 37
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", instances.plant_port(instance)))
        except OSError:
            pytest.skip(f"UDP {instances.plant_port(instance)} is in use on this machine")
    gcs = free_udp_port()
    with Process(hexsim_command("plant", "--instance", str(instance), "--speed", "2")) as plant:
        line = plant.wait_line(r"listening on", 30.0)
        assert line.endswith(f"127.0.0.1:{instances.plant_port(instance)}"), line
        with Process(hexlink_command("companion", "--instance", str(instance), "--gcs-port", str(gcs),
                                     "--no-gcs-push")) as companion:
            line = companion.wait_line(r"ground stations on", 30.0)
            assert f"instance {instance} (system {instance + 1})" in line, line
            assert f"plant 127.0.0.1:{instances.plant_port(instance)}" in line, line
            with Probe(("127.0.0.1", gcs)) as probe:
                _heartbeat_from(probe, instance + 1, 20.0)
                # The plant's states reach the vehicle: its position is valid.
                position = probe.wait_for(lambda m: m.get_type() == "GLOBAL_POSITION_INT", 20.0,
                                          "GLOBAL_POSITION_INT (the plant's states)")
    lat, lon, _ = instances.instance_home(instance)
    assert position.get_srcSystem() == instance + 1
    assert abs(position.lat - lat * 1e7) < 20 and abs(position.lon - lon * 1e7) < 20


def test_sitl_count_starts_k_pairs_with_consecutive_ports_and_ids():
    base = _free_consecutive_udp_ports(3)
    with Process(hexlink_command("sitl", "--count", "3", "--instance", "2", "--gcs-port", str(base),
                                 "--no-gcs-push", "--lockstep", "--speed", "1")) as fleet:
        fleet.wait_line(r"3 pairs, instances 2\.\.4", 30.0)
        for k in range(3):
            with Probe(("127.0.0.1", base + k)) as probe:
                _heartbeat_from(probe, 3 + k, 30.0)
        # Each pair's companion says which instance and system id it is; a heartbeat can
        # arrive before that line has been read from the pipe, so wait for each line.
        lines = [fleet.wait_line(rf"instance {k} \(system .*ground stations on", 30.0) for k in (2, 3, 4)]
    assert sorted(re.search(r"instance (\d+) \(system (\d+)\)", line).groups() for line in lines) == [
        ("2", "3"), ("3", "4"), ("4", "5")]
    assert sum("ground stations on" in line for line in fleet.stderr) == 3


def test_sitl_count_flies_a_mission_on_each_pair_and_prints_each_real_time_factor():
    proc = subprocess.run(hexlink_command("sitl", PLANAR, "--count", "2", "--lockstep", "--gcs-port", "0",
                                          "--no-gcs-push", "--json"),
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    pairs = json.loads(proc.stdout.strip().splitlines()[-1])
    assert [(p["instance"], p["system_id"], p["status"]) for p in pairs] == [(0, 1, "completed"), (1, 2, "completed")]
    assert all(p["realtime_factor"] > 0.0 for p in pairs)
    # Lockstep: the same mission from the same home is the same flight, pair by pair.
    assert pairs[0]["offset_m"] == pairs[1]["offset_m"] and pairs[0]["flight_time_s"] == pairs[1]["flight_time_s"]


# --- bad input: one sentence, exit 2 ---------------------------------------------------------

BAD_INSTANCES = st.one_of(st.integers(max_value=-1), st.integers(min_value=instances.MAX_INSTANCE + 1)).map(str)
BAD_HOMES = st.one_of(
    st.tuples(st.floats(allow_nan=True), st.floats(allow_nan=True), st.floats(allow_nan=True))
    .filter(lambda h: not (abs(h[0]) <= 90 and abs(h[1]) <= 180 and -1000 <= h[2] <= 10_000))
    .map(lambda h: ",".join(map(repr, h))),
    st.sampled_from(["0,0", "0,0,0,0", "a,b,c", "", "nan,0,0", "0,inf,0", "0,0,1e300"]))
COMMANDS = [
    (hexlink.cli.main, "hexlink", ["sitl", "--gcs-port", "0"]),
    (hexlink.cli.main, "hexlink", ["companion", "--gcs-port", "0", "--plant", "127.0.0.1:9"]),
    (sim.cli.main, "hexsim", ["plant", "--port", "0"]),
]


@pytest.mark.parametrize(("main", "prog", "argv"), COMMANDS, ids=[c[2][0] for c in COMMANDS])
def test_an_instance_out_of_range_is_one_sentence(main, prog, argv):
    @settings(max_examples=15, deadline=None)
    @given(value=BAD_INSTANCES)
    def check(value):
        line = refusal(main, prog, [*argv, f"--instance={value}"])
        assert f"--instance {value} is not an instance number 0-{instances.MAX_INSTANCE}" in line, line

    check()


@pytest.mark.parametrize(("main", "prog", "argv"), COMMANDS, ids=[c[2][0] for c in COMMANDS])
def test_a_home_that_is_not_three_numbers_in_range_is_one_sentence(main, prog, argv):
    @settings(max_examples=15, deadline=None)
    @given(home=BAD_HOMES)
    def check(home):
        line = refusal(main, prog, [*argv, f"--home={home}"])
        assert "--home" in line, line

    check()


@settings(max_examples=20, deadline=None)
@given(count=st.integers(max_value=0))
def test_a_count_below_one_is_one_sentence(count):
    line = refusal(hexlink.cli.main, "hexlink", ["sitl", "--gcs-port", "0", f"--count={count}"])
    assert f"--count {count} is not a number of vehicles (1 or more)" in line, line


def test_a_count_beyond_the_last_instance_is_one_sentence():
    line = refusal(hexlink.cli.main, "hexlink", ["sitl", "--gcs-port", "0", "--instance", "240", "--count", "5"])
    assert "--count 5 from instance 240 ends at instance 244" in line, line


def test_through_the_console_script():
    proc = subprocess.run(hexlink_command("sitl", "--count", "0"), capture_output=True, text=True, timeout=120,
                          check=False)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip() == "hexlink: error: --count 0 is not a number of vehicles (1 or more)"
