"""sim.plant: the plant server's rules without sockets (fed packets and a fake wall clock),
then ``hexsim plant`` as a real process on a real port."""

from __future__ import annotations

import math
import signal
import socket

import pytest
from sitl_helpers import Process, free_udp_port, hexsim_command, wait_until

from hexlink.airframe import OmniHexParams, PlanarHexParams
from hexlink.link import MessageLayout, UdpEndpoint, mavlink
from sim import planar_hex
from sim.plant import PlantServer
from sim.rotors import ideal_rotors

COMPANION = ("127.0.0.1", 40001)
_CONTROLS = MessageLayout(mavlink.MAVLink_hil_actuator_controls_message)
_ODOMETRY = MessageLayout(mavlink.MAVLink_odometry_message)


class _Wire:
    """Packs what a companion would send and parses what the plant sends back."""

    def __init__(self):
        self.rx = UdpEndpoint()  # parse only; never used as a socket here
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)

    def packets(self, data: bytes):
        return self.rx.parse(data, COMPANION)

    def heartbeat(self):
        return self.packets(self.mav.heartbeat_encode(13, 12, 0, 0, 0).pack(self.mav))

    def controls(self, time_us: int, values, armed: bool = True):
        c = list(values) + [0.0] * (16 - len(values))
        return self.packets(_CONTROLS.pack(0, 1, 1, time_us, 1, *c, 128 if armed else 0))

    def states(self, out):
        """Decoded ODOMETRY messages of the plant's output."""
        checker = mavlink.MAVLink(None)
        found = []
        for data, address in out:
            assert address == COMPANION
            for packet in self.rx.parse(data, ("127.0.0.1", 1)):
                if packet.msgid == mavlink.MAVLINK_MSG_ID_ODOMETRY:
                    found.append(checker.decode(bytearray(packet.raw)))
        return found


@pytest.fixture
def wire():
    w = _Wire()
    yield w
    w.rx.close()



def _notes(server: PlantServer) -> list[str]:
    """What ``server`` said: the list whose ``append`` it was given as ``say`` (read through
    the method, not an attribute set on the server: the compiled build's server has none
    to spare)."""
    return server.say.__self__  # type: ignore[attr-defined]

def _lockstep(**kw) -> PlantServer:
    notes: list[str] = []
    server = PlantServer(PlanarHexParams(), lockstep=True, say=notes.append, **kw)
    return server


def test_lockstep_sends_t0_then_steps_only_on_controls_stamped_with_the_awaited_time(wire):
    plant = _lockstep()
    assert plant.poll(0.0) == []  # nobody to talk to yet
    [first] = wire.states(plant.handle(wire.heartbeat(), COMPANION, 0.0))
    assert first.time_usec == 0 and first.frame_id == first.child_frame_id == mavlink.MAV_FRAME_LOCAL_NED
    hover = PlanarHexParams().hover_thrust_n / 25.0
    [second] = wire.states(plant.handle(wire.controls(0, [hover] * 6), COMPANION, 0.001))
    assert second.time_usec == 4000
    # A duplicate (the same stamp again) and a late one are ignored; so is a future one.
    for stamp in (0, 0, 12000):
        assert plant.handle(wire.controls(stamp, [hover] * 6), COMPANION, 0.002) == []
    assert plant.counters.controls_stale == 3 and plant.steps == 4
    [third] = wire.states(plant.handle(wire.controls(4000, [hover] * 6), COMPANION, 0.003))
    assert third.time_usec == 8000


def test_lockstep_resends_with_backoff_and_never_blocks(wire):
    plant = _lockstep(resend_s=0.005)
    plant.handle(wire.heartbeat(), COMPANION, 0.0)
    assert wire.states(plant.poll(0.004)) == []  # a heartbeat, no re-send yet
    resent = [t for t in (0.0051, 0.0149, 0.0152, 0.0353) if wire.states(plant.poll(t))]
    assert resent == [0.0051, 0.0152, 0.0353]  # after 5 ms, then 10, then 20: doubling
    assert plant.next_wakeup(0.0353) == pytest.approx(0.0753)
    assert plant.steps == 0  # time does not move without controls
    # Silence for 0.5 s is said once, and so is the return of controls.
    hover = [PlanarHexParams().hover_thrust_n / 25.0] * 6
    plant.handle(wire.controls(0, hover), COMPANION, 1.0)
    plant.poll(1.6)
    plant.poll(1.7)
    assert len([n for n in _notes(plant) if "no controls" in n]) == 1
    plant.handle(wire.controls(4000, hover), COMPANION, 1.8)
    assert any("back" in n for n in _notes(plant))


def test_invalid_controls_are_counted_and_the_last_valid_command_stays(wire):
    plant = _lockstep()
    plant.handle(wire.heartbeat(), COMPANION, 0.0)
    good = [0.5] * 6
    plant.handle(wire.controls(0, good), COMPANION, 0.0)
    for bad in ([math.nan] + [0.5] * 5, [1.5] * 6, [-0.1] + [0.5] * 5, [math.inf] * 6):
        assert plant.handle(wire.controls(4000, bad), COMPANION, 0.0) == []
    assert plant.counters.controls_invalid == 4 and plant.steps == 4
    assert plant.thrusts_n == [0.5 * 25.0] * 6
    # Disarmed: motors off whatever the channels say.
    plant.handle(wire.controls(4000, good, armed=False), COMPANION, 0.0)
    assert plant.thrusts_n == [0.0] * 6


def test_lockstep_physics_is_closed_loops_physics_bit_for_bit(wire):
    """The plant integrates exactly as sim/closed_loop.py: t = steps * dt, thrusts held
    (ideal rotors here, so the reference is the bare RK4 step; with rotor lag both runners
    step the same sim.plant_model.PlantModel, tests/test_sitl.py)."""
    params = ideal_rotors(PlanarHexParams())
    plant = PlantServer(params, lockstep=True, say=lambda _line: None)
    plant.handle(wire.heartbeat(), COMPANION, 0.0)
    config = planar_hex.PlanarPlantConfig(params)
    x = planar_hex.initial_state()
    commands = [[0.46, 0.47, 0.45, 0.46, 0.44, 0.48], [0.5, 0.4, 0.5, 0.4, 0.5, 0.4]] * 30
    steps = 0
    for k, c in enumerate(commands):
        out = plant.handle(wire.controls(k * 4000, c), COMPANION, 0.0)
        # What the plant applies: the float32 ratios the link carries, times thrust_max.
        sent = _CONTROLS.unpack(wire.controls(0, c)[0].raw)[2:8]
        thrusts = [v * params.thrust_max_n for v in sent]
        for _ in range(4):
            x = planar_hex.step(steps * 0.001, x, thrusts, config, 0.001)
            steps += 1
        [state] = wire.states(out)
        assert state.time_usec == steps * 1000
    assert plant.x == x  # float64, never rounded by the link


def _run_wall_clock(plant: PlantServer, start_s: float, end_s: float) -> None:
    """Poll as the serve loop does, millisecond by millisecond of wall time."""
    for k in range(round(start_s * 1000), round(end_s * 1000) + 1):
        plant.poll(k / 1000.0)


def test_real_time_follows_the_wall_clock_and_cuts_the_motors_after_half_a_second(wire):
    notes: list[str] = []
    plant = PlantServer(PlanarHexParams(), speed=4.0, say=notes.append)
    plant.handle(wire.heartbeat(), COMPANION, 0.0)
    assert wire.states(plant.poll(0.0))[0].time_usec == 0
    assert plant.poll(0.0009) == []  # 3.6 ms of sim time: no control period yet
    [state] = wire.states(plant.poll(0.001))
    assert state.time_usec == 4000
    _run_wall_clock(plant, 0.002, 0.25)
    assert plant.time_s == pytest.approx(1.0) and plant.counters.lag_skips == 0
    # Controls are held; a stale one (older than the last applied) is ignored.
    plant.handle(wire.controls(plant.time_us, [0.5] * 6), COMPANION, 0.25)
    assert plant.thrusts_n == [12.5] * 6
    plant.handle(wire.controls(0, [0.1] * 6), COMPANION, 0.25)
    assert plant.thrusts_n == [12.5] * 6 and plant.counters.controls_stale == 1
    _run_wall_clock(plant, 0.251, 0.749)
    assert plant.thrusts_n == [12.5] * 6 and not notes
    _run_wall_clock(plant, 0.750, 0.751)  # 0.5 s after the last controls
    assert plant.thrusts_n == [0.0] * 6 and plant.counters.motor_cuts == 1
    assert len(notes) == 1 and "motors cut" in notes[0]
    _run_wall_clock(plant, 0.752, 0.9)
    assert len(notes) == 1  # said once
    plant.handle(wire.controls(plant.time_us, [0.5] * 6), COMPANION, 0.9)
    assert plant.thrusts_n == [12.5] * 6 and "motors running" in notes[-1]


def test_real_time_skips_ahead_instead_of_replaying_a_stall(wire):
    plant = PlantServer(PlanarHexParams(), speed=1.0, say=lambda s: None)
    plant.poll(0.0)
    plant.poll(10.0)  # the process was stopped for 10 s
    assert plant.counters.lag_skips == 1 and plant.time_s < 0.01


def test_omni_plant_takes_signed_controls():
    wire = _Wire()
    plant = PlantServer(OmniHexParams(), lockstep=True, say=lambda s: None)
    plant.handle(wire.heartbeat(), COMPANION, 0.0)
    assert wire.states(plant.handle(wire.controls(0, [-0.5, 0.5, -1.0, 1.0, 0.0, 0.25]), COMPANION, 0.0))
    assert plant.thrusts_n == [-3.0, 3.0, -6.0, 6.0, 0.0, 1.5]
    assert plant.handle(wire.controls(4000, [-1.5] + [0.0] * 5), COMPANION, 0.0) == []
    assert plant.counters.controls_invalid == 1
    wire.rx.close()


def test_hil_state_quaternion_is_the_same_truth_in_px4_form(wire):
    plant = _lockstep(home=(47.0, 8.0, 500.0))
    plant.x[0], plant.x[2], plant.x[4] = 111.0, 0.0, -20.0  # 111 m north, 20 m up
    out = plant.handle(wire.heartbeat(), COMPANION, 0.0)
    checker = mavlink.MAVLink(None)
    [hil] = [checker.decode(bytearray(p.raw)) for d, _ in out for p in wire.rx.parse(d, COMPANION)
             if p.msgid == mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION]
    assert hil.lat == pytest.approx(47.001e7, abs=2e3) and hil.lon == 8.0e7 and hil.alt == 520_000
    assert hil.zacc == pytest.approx(-1000, abs=1)  # at rest: the accelerometer reads -1 g in z


# --- the command, a real process on a real port ---------------------------------------------


def test_hexsim_plant_counts_garbage_and_stops_with_a_stats_line():
    port = free_udp_port()
    with Process(hexsim_command("plant", "--lockstep", "--port", str(port))) as plant:
        plant.wait_line(rf"listening on 127\.0\.0\.1:{port}", 20.0)
        probe = UdpEndpoint(src_system=1, src_component=1)
        mav = probe.mav
        good = mav.heartbeat_encode(13, 12, 0, 0, 0).pack(mav)
        for blob in (b"\x00" * 10, b"\xfd\xff\x00", good[:-1] + b"\x00", good[:7]):
            probe.send_bytes(blob, ("127.0.0.1", port))
        probe.send_bytes(good, ("127.0.0.1", port))
        # The plant answers the heartbeat's sender with the state at t = 0.
        got = wait_until(lambda: probe.receive(0.1), 10.0, "the first state")
        assert any(p.msgid == mavlink.MAVLINK_MSG_ID_ODOMETRY for p in got[0])
        plant.signal(signal.SIGTERM)
        assert plant.wait(10.0) == 0
        stats = plant.wait_line(r"stats:", 5.0)
        bad = int(stats.split(" bad packets")[0].rsplit(" ", 1)[1])
        assert bad >= 3
        probe.close()


def test_hexsim_plant_port_in_use_is_one_sentence():
    holder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    holder.bind(("127.0.0.1", 0))
    port = holder.getsockname()[1]
    try:
        with Process(hexsim_command("plant", "--port", str(port))) as plant:
            assert plant.wait(20.0) == 2
            assert plant.stderr == [f"hexsim: error: UDP port {port} on 127.0.0.1 is already in use by another program"]
    finally:
        holder.close()


@pytest.mark.parametrize(("argv", "sentence"), [
    (("--wind", "1,2"), "hexsim: error: --wind takes three finite numbers N,E,D in m/s, such as 0,5,0; got '1,2'"),
    (("--airframe", "omni-hex", "--velocity-products"),
     ("hexsim: error: --velocity-products acts on seed 000's eq. 5 terms of the planar-hex plant; "
     "the omni-hex plant has none")),
    (("--turbulence-height", "20"),
     ("hexsim: error: --turbulence-height sets the turbulence of --turbulence: give --turbulence "
     "light|moderate|severe too")),
])
def test_hexsim_plant_bad_aerodynamics_options_are_one_sentence(argv, sentence):
    with Process(hexsim_command("plant", "--port", "0", *argv)) as plant:
        assert plant.wait(20.0) == 2
        assert plant.stderr == [sentence]


def test_a_plant_started_with_exit_with_parent_looks_for_its_parent_every_tenth_of_a_second(monkeypatch):
    """--exit-with-parent: the parent id is looked at (a system call) at most every 0.1 s of
    the loop's clock, not on each of its thousands of passes a second, and a change of it
    stops the loop at the next look."""
    from sim import plant_command

    parent = [4242]
    looks = []

    def getppid():
        looks.append(now[0])
        return parent[0]

    now = [0.0]
    monkeypatch.setattr(plant_command.sys, "platform", "not-linux")  # no prctl in this process
    monkeypatch.setattr(plant_command.os, "getppid", getppid)
    stop = plant_command._or_orphaned(lambda: False, clock=lambda: now[0])
    for k in range(1000):  # a thousand passes within 50 ms: one look
        now[0] = k * 5e-5
        assert not stop()
    assert looks == [0.0, 0.0]  # the parent taken at the start, then the first pass's look
    parent[0] = 1  # the parent died: the plant was re-parented
    now[0] = 0.0999
    assert not stop()
    now[0] = 0.1
    assert stop()
    assert not plant_command._or_orphaned(lambda: False, clock=lambda: now[0])()  # a new parent: fine
    assert plant_command._or_orphaned(lambda: True, clock=lambda: now[0])()  # a signal stops it at once
