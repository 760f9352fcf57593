"""``hexlink bench``: how fast the pieces run on this machine.

Benchmarks live here, in ``sim``, because they drive the plant; ``hexlink bench`` is the
command the issues name, so hexlink's CLI loads this module by name (the only place the
companion's command line reaches into ``sim``; nothing in ``hexlink`` imports it).

Each benchmark is a function returning a dict of figures; the command merges them into one
JSON object. Later issues add their functions to ``BENCHMARKS``.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from collections.abc import Callable

from hexlink.airframe import OmniHexParams, PlanarHexParams
from hexlink.control import build_kind
from hexlink.control.omni import OmniController
from hexlink.control.route import build_route
from hexlink.controllers import controller_names, planar_controller
from hexlink.flight_plan import Waypoint
from hexlink.mission.items import MAV_CMD_WAYPOINT_USER_1
from sim import omni_hex, planar_hex
from sim.closed_loop import RunConfig, fly_planar
from sim.rotors import ideal_rotors
from sim.turbulence import dryden
from sim.wind import Wind

__all__ = ["BENCHMARKS", "add_arguments", "estimate_benchmarks", "flood_benchmarks", "mission_upload_benchmarks", "omni_benchmarks",
           "planar_benchmarks", "run", "sweep_benchmarks", "tlog_read_benchmarks"]

# Seed 000 test 4: corners, climbs, descents and heading changes, so every branch runs.
_TEST4 = [(0, 0, 0, 0), (80, 20, 30, 0.78), (110, 50, 33, -0.52), (40, 90, 15, -0.78),
          (90, 110, 20, 0.2), (0, 0, 0, 0)]


def _test4_waypoints() -> list[Waypoint]:
    return [Waypoint((n, e, -h), yaw_rad=yaw, seq=i) for i, (n, e, h, yaw) in enumerate(_TEST4)]


def _median_us(samples_ns: list[int]) -> float:
    return statistics.median(samples_ns) / 1000.0


def _controller_step_us(name: str, steps: int) -> float:
    """Median time of one controller step along a real flight (states from the plant)."""
    model = PlanarHexParams()
    route = build_route((0.0, 0.0, 0.0), _test4_waypoints())
    controller = planar_controller(name, model, route)
    plant = planar_hex.PlanarPlantConfig(model)
    x = planar_hex.initial_state()
    t = 0.0
    memory = controller.initial_memory(planar_hex.to_vehicle_state(t, x))
    samples = []
    clock = time.perf_counter_ns
    for _ in range(steps):
        state = planar_hex.to_vehicle_state(t, x)
        t0 = clock()
        thrusts, memory, _ = controller.step(state, memory)
        samples.append(clock() - t0)
        for _ in range(4):
            x = planar_hex.step(t, x, thrusts, plant, 0.001)
            t += 0.001
    return _median_us(samples)


def _plant_step_us(steps: int) -> float:
    model = PlanarHexParams()
    plant = planar_hex.PlanarPlantConfig(model)
    x = planar_hex.initial_state((0.0, 0.0, -10.0))
    u = [model.hover_thrust_n * f for f in (1.02, 0.99, 1.01, 0.98, 1.0, 1.0)]
    samples = []
    clock = time.perf_counter_ns
    for k in range(steps):
        t0 = clock()
        x = planar_hex.step(k * 0.001, x, u, plant, 0.001)
        samples.append(clock() - t0)
    return _median_us(samples)


# The turbulence row's air: 5 m/s from the west plus moderate Dryden turbulence (seed 0).
_BENCH_WIND = Wind((0.0, 5.0, 0.0), turbulence=dryden("moderate", (0.0, 5.0, 0.0)))


def planar_benchmarks(quick: bool = False) -> dict:
    """Seed 000 figures: controller steps, plant step, closed-loop real-time factor (still
    air, and in wind with turbulence), and whether the control laws measured are the
    compiled build or the interpreted source."""
    steps = 2000 if quick else 10000
    # The closed loop with ideal rotors (the papers', and this row's history), with the
    # airframe's rotor lag (sim.rotors: each physics step moves the six rotor speeds), and in
    # wind with turbulence (sim.turbulence).
    result = fly_planar(_test4_waypoints(), "path", ideal_rotors(PlanarHexParams()))
    lagging = fly_planar(_test4_waypoints(), "path", PlanarHexParams())
    windy = fly_planar(_test4_waypoints(), "path", config=RunConfig(wind=_BENCH_WIND,
                                                                     max_time_s=30.0 if quick else None))
    return {
        "controller_build": build_kind(),
        "plant_build": build_kind(["sim.integrate", "sim.motors", "sim.turbulence", "sim.wind", "sim.planar_hex",
                                   "sim.omni_hex", "sim.rotors", "sim.plant_model"]),
        "controller_us": {name: round(_controller_step_us(name, steps), 2)
                          for name in controller_names("planar-hex")},
        "plant_step_us": {"planar-hex": round(_plant_step_us(steps * 4), 2)},
        "closed_loop_realtime_factor": round(result.realtime_factor, 1),
        "closed_loop_realtime_factor_rotor_lag": round(lagging.realtime_factor, 1),
        "closed_loop_turbulence_realtime_factor": round(windy.realtime_factor, 1),
    }


# Seed 001, Section 4 (missions/seed001_mission.plan): NED metres, ZYX roll/pitch/yaw deg.
_SEED001 = [((0, 0, -10), 0.0, 0.0, 0.0), ((0, 0, -10), 0.0, 0.0, -90.0),
            ((0, 0, -10), 73.897886248, -25.658906273, -56.309932474),
            ((10, 0, -10), 73.897886248, -25.658906273, -56.309932474),
            ((10, -10, -10), 73.897886248, -25.658906273, -56.309932474)]


def omni_benchmarks(quick: bool = False) -> dict:
    """Seed 001 figures: a full omni controller step (sequencing, eq. 29, allocation) and
    one omni-hex plant step (RK4 + ground), both timed along the paper's timed mission."""
    waypoints = [Waypoint(p, yaw_rad=math.radians(y), roll_rad=math.radians(r), pitch_rad=math.radians(q),
                          command=MAV_CMD_WAYPOINT_USER_1, seq=i)
                 for i, (p, r, q, y) in enumerate(_SEED001)]
    model = OmniHexParams()
    plant = omni_hex.OmniPlantConfig(model)
    steps = 2500 if quick else 12500  # 250 Hz: 10 s or the whole 50 s mission
    figures: dict = {"controller_us": {}, "plant_step_us": {}}
    clock = time.perf_counter_ns
    for name in controller_names("omni-hex"):
        controller = OmniController.from_waypoints(name, model, waypoints, timed_s=10.0)
        x = omni_hex.initial_state()
        t = 0.0
        memory = controller.initial_memory(omni_hex.to_vehicle_state(t, x))
        control_ns, plant_ns = [], []
        for k in range(steps):
            state = omni_hex.to_vehicle_state(t, x)
            t0 = clock()
            thrusts, memory, _ = controller.step(state, memory)
            control_ns.append(clock() - t0)
            for j in range(4):
                t0 = clock()
                x = omni_hex.step(t, x, thrusts, plant, 0.001)
                plant_ns.append(clock() - t0)
                t = (4 * k + j + 1) * 0.001
        figures["controller_us"][name] = round(_median_us(control_ns), 2)
        if name == "lyapunov":
            figures["plant_step_us"]["omni-hex"] = round(_median_us(plant_ns), 2)
    return figures


def sitl_benchmarks(quick: bool = False) -> dict:
    """The lockstep SITL pair: two processes, real UDP on 127.0.0.1, 250 Hz control, seed
    000 test 4's route with the path controller (quick: its first 10 s of sim time), flying
    on the plant's truth, and again with the plant's default sensors and the companion
    flying on its filter's estimate (``--sensors default --state estimate``, issue 13)."""
    from hexlink.mission.items import (
        MAV_CMD_NAV_WAYPOINT,
        MAV_FRAME_LOCAL_NED,
        Mission,
        MissionItem,
    )
    from sim.closed_loop import RunConfig
    from sim.sitl import SitlOptions, fly_sitl

    items = tuple(MissionItem(MAV_CMD_NAV_WAYPOINT, MAV_FRAME_LOCAL_NED, n, e, -h, param4=math.degrees(yaw))
                  for n, e, h, yaw in _TEST4)
    mission = Mission(items, (47.397742, 8.545594, 488.0))
    config = RunConfig(max_time_s=10.0 if quick else None)
    truth = fly_sitl(mission, PlanarHexParams(), "planar-hex", "path", SitlOptions(lockstep=True, gcs_port=0),
                     config=config)
    sensors = fly_sitl(mission, PlanarHexParams(), "planar-hex", "path",
                       SitlOptions(lockstep=True, gcs_port=0, sensors="default", state_source="estimate"),
                       config=config)
    return {"sitl_lockstep_realtime_factor": round(truth.result.realtime_factor, 1),
            "sitl_lockstep_sensors_realtime_factor": round(sensors.result.realtime_factor, 1)}


def mission_upload_benchmarks(quick: bool = False) -> dict:
    """1000 MISSION_ITEM_INT over UDP to a served SITL pair (``serve_sitl`` in a thread, the
    plant in its process), uploaded by the ``hexlink mission upload`` client; items per
    second of wall time from MISSION_COUNT to the final ACK (quick: 200 items)."""
    import threading

    from hexlink.gcs_client import GcsClient
    from hexlink.link import free_udp_port
    from hexlink.mission.items import (
        MAV_CMD_NAV_WAYPOINT,
        MAV_FRAME_GLOBAL_RELATIVE_ALT,
        MissionItem,
    )
    from sim.sitl import SitlOptions, serve_sitl

    count = 200 if quick else 1000
    lat, lon = 47.397742, 8.545594
    items = [MissionItem(MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_RELATIVE_ALT, lat + 1e-5 * (i % 100),
                         lon + 1e-5 * (i // 100), 5.0) for i in range(count)]
    port = free_udp_port()  # for the GCS link
    stop = threading.Event()
    errors: list[BaseException] = []

    def serve() -> None:
        try:
            serve_sitl(PlanarHexParams(), "planar-hex", "path", SitlOptions(lockstep=False, gcs_port=port),
                       stop.is_set)
        except BaseException as exc:  # noqa: BLE001 - reported by the caller's thread
            errors.append(exc)

    server = threading.Thread(target=serve, name="bench-sitl", daemon=True)
    server.start()
    try:
        with GcsClient(("127.0.0.1", port)) as client:
            client.connect(timeout_s=30.0)
            t0 = time.perf_counter()
            client.upload_mission(items)
            elapsed = time.perf_counter() - t0
    finally:
        stop.set()
        server.join(timeout=10.0)
    if errors:
        raise errors[0]
    return {"mission_upload_items_per_s": round(count / elapsed), "mission_upload_wall_s":
            round(elapsed, 3)}


def flood_benchmarks(quick: bool = False) -> dict:
    """A hover at 5 m on a served SITL pair at ``--speed 5`` while another process sends
    20,000 PARAM_REQUEST_LIST in one second of wall time (quick: 2,000):
    :func:`sim.flood_figures.hover_under_flood`. The companion's worst control-period
    lateness (ms, wall time from a state's arrival to its answer; an upper bound, see
    :mod:`hexlink.companion.loop`) and its 99.9 % quantile over the flood and the 3 s of sim
    time after it, the same over a quiet 2 s of the hover before, states skipped (control
    periods missed) and the largest height change (cm)."""
    from sim.flood_figures import FloodCase, hover_under_flood

    case = FloodCase("params20000_x5", 5.0, 2000 if quick else 20000, 1.0, ("param_list",))
    f = hover_under_flood(case)
    return {"flood": {
        "worst_control_lateness_ms": f["worst_control_lateness_ms"],
        "control_lateness_p999_ms": f["control_lateness_p999_ms"],
        "quiet_worst_control_lateness_ms": f["quiet_worst_control_lateness_ms"],
        "skipped_states": f["skipped_states"], "states": f["states"],
        "quiet_skipped_states": f["quiet_skipped_states"], "quiet_states": f["quiet_states"],
        "height_change_cm": f["height_change_cm"], "quiet_height_change_cm": f["quiet_height_change_cm"],
        "motor_cuts": f["motor_cuts"], "param_lists": f["param_lists"],
        "gcs_datagrams_read": f["gcs_datagrams_read"],
    }}


def tlog_read_benchmarks(quick: bool = False) -> dict:
    """Reading a 10-minute log of the lockstep SITL pair at 250 Hz (both links: ODOMETRY,
    HIL_STATE_QUATERNION, HIL_ACTUATOR_CONTROLS and the ground station's telemetry), made
    on the fly in a temporary folder: a 20 s flight of seed 000 test 4's route, its records
    repeated with shifted timestamps to 10 minutes (quick: 5 s repeated to 1 minute). Wall
    seconds per 10 minutes of log: ``extract_flight`` (what ``hexlink report`` reads) and
    an iteration over every record."""
    import tempfile
    from pathlib import Path

    from hexlink.mission.items import (
        MAV_CMD_NAV_WAYPOINT,
        MAV_FRAME_LOCAL_NED,
        Mission,
        MissionItem,
    )
    from hexlink.tlog import TlogWriter, read_tlog
    from hexlink.tlog_flight import extract_flight
    from sim.closed_loop import RunConfig
    from sim.sitl import SitlOptions, fly_sitl

    flown_s, log_s = (5.0, 60.0) if quick else (20.0, 600.0)
    items = tuple(MissionItem(MAV_CMD_NAV_WAYPOINT, MAV_FRAME_LOCAL_NED, n, e, -h, param4=math.degrees(yaw))
                  for n, e, h, yaw in _TEST4)
    with tempfile.TemporaryDirectory() as folder:
        flight, log = Path(folder) / "flight.tlog", Path(folder) / "long.tlog"
        fly_sitl(Mission(items, (47.397742, 8.545594, 488.0)), PlanarHexParams(), "planar-hex", "path",
                 SitlOptions(lockstep=True, gcs_port=0, log_path=str(flight)),
                 config=RunConfig(max_time_s=flown_s))
        records = [(t, bytes(msg.get_msgbuf())) for t, msg in read_tlog(flight)]
        span_us = records[-1][0] - records[0][0] + 4000
        copies = math.ceil(log_s * 1e6 / span_us)
        with TlogWriter(log) as out:
            for k in range(copies):
                for t, packet in records:
                    out.write(packet, t + k * span_us)
        scale = 600.0 / (copies * span_us / 1e6)
        t0 = time.perf_counter()
        extract_flight(log)
        t1 = time.perf_counter()
        count = sum(1 for _ in read_tlog(log))
        t2 = time.perf_counter()
    return {"tlog_read_s_per_10min_250hz": {"extract_flight": round((t1 - t0) * scale, 3),
                                            "every_record": round((t2 - t1) * scale, 3),
                                            "records_per_10min": round(count * scale)}}


def sweep_benchmarks(quick: bool = False) -> dict:
    """``hexsim sweep``'s throughput (:mod:`sim.sweep_throughput`, whose docstring says what
    each figure includes): seed 000 test 4's route with the path controller and the paper's
    noise, 12 runs on 2 local worker processes and then on a local Dask cluster of 2 workers
    (when distributed is installed), against one run alone before and after, in sim seconds
    per wall second (quick: 4 runs of 10 s of sim time)."""
    import importlib.util
    import tempfile
    from pathlib import Path

    from hexlink.mission.files import save_mission
    from hexlink.mission.items import (
        MAV_CMD_NAV_WAYPOINT,
        MAV_FRAME_LOCAL_NED,
        Mission,
        MissionItem,
    )
    from sim.sweep_throughput import throughput

    items = tuple(MissionItem(MAV_CMD_NAV_WAYPOINT, MAV_FRAME_LOCAL_NED, n, e, -h, param4=math.degrees(yaw))
                  for n, e, h, yaw in _TEST4)
    dask = importlib.util.find_spec("distributed") is not None
    with tempfile.TemporaryDirectory() as folder:
        plan = Path(folder) / "test4.plan"
        save_mission(Mission(items, (47.397742, 8.545594, 488.0)), plan)
        argv = (str(plan), "--controller=path", *(["--max-time=10"] if quick else []))
        figures = throughput(2, argv, 4 if quick else 12, ("local", "dask") if dask else ("local",))
    out: dict = {"sweep_throughput": figures["local"]}
    if dask:
        out["dask_throughput"] = {**figures["dask"], "dask_over_pool": figures["dask_over_pool"],
                                  "dask_over_pool_cold": figures["dask_over_pool_cold"]}
    else:
        out["dask_throughput"] = "not measured: pip install 'hexlink[cluster]'"
    return out


def estimate_benchmarks(quick: bool = False) -> dict:
    """Issue 13: the navigation filter's step (synthetic samples, hexlink.estimation.bench)
    and the in-process closed loop flying on the filter's estimate (seed 000 test 4, default
    sensors), against the same loop on the truth."""
    from hexlink.estimation.bench import filter_benchmarks

    config = RunConfig(state_source="estimate", max_time_s=30.0 if quick else None)
    estimate = fly_planar(_test4_waypoints(), "path", PlanarHexParams(), config)
    return {**filter_benchmarks(quick),
            "closed_loop_estimate_realtime_factor": round(estimate.realtime_factor, 1)}


BENCHMARKS: list[Callable[[bool], dict]] = [planar_benchmarks, omni_benchmarks, sitl_benchmarks,
                                             mission_upload_benchmarks, flood_benchmarks,
                                             tlog_read_benchmarks, sweep_benchmarks, estimate_benchmarks]


def _merge(into: dict, new: dict) -> None:
    for key, value in new.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            _merge(into[key], value)
        else:
            into[key] = value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    parser.add_argument("--quick", action="store_true", help="fewer samples (a smoke test, not a measurement)")


def run(args: argparse.Namespace) -> int:
    figures: dict = {}
    for bench in BENCHMARKS:
        if not args.json:
            print(f"running {bench.__name__} ...", file=sys.stderr)
        _merge(figures, bench(args.quick))
    if args.json:
        print(json.dumps(figures))
    else:
        _print_figures(figures)
    return 0


def _print_figures(figures: dict, indent: str = "") -> None:
    for key, value in figures.items():
        if isinstance(value, dict):
            print(f"{indent}{key}:")
            _print_figures(value, indent + "  ")
        else:
            print(f"{indent}{key}: {value}")
