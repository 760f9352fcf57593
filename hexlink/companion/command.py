"""``hexlink companion``: the companion process on its sockets (plant link, GCS link, log).

Builds the vehicle, the core (:mod:`hexlink.companion.core`) and the socket loop
(:mod:`hexlink.companion.loop`), and with ``--mission`` the mission starter
(:mod:`hexlink.companion.mission_start`); runs until Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import signal

from hexlink import gains_file
from hexlink.airframe import OmniHexParams, load_airframe
from hexlink.cli_support import add_companion_arguments, companion_instance
from hexlink.companion.core import make_vehicle
from hexlink.companion.loop import CompanionLoop, open_gcs_link, open_plant_link
from hexlink.companion.mission_start import MissionStarter
from hexlink.controllers import check_controller, default_controller
from hexlink.instances import plant_port
from hexlink.link import DEFAULT_HOST, PLANT_PORT, parse_address
from hexlink.navigation import mission_to_waypoints
from hexlink.scripts import say
from hexlink.tlog import TlogWriter

__all__ = ["add_arguments", "run"]


def _stderr(line: str) -> None:
    say(line)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--plant", default=None, metavar="HOST:PORT",
                        help=f"where the plant listens (default: {DEFAULT_HOST}:{PLANT_PORT} + the instance)")
    add_companion_arguments(parser)
    gains_file.add_argument(parser)
    parser.add_argument("--plant-signing-key", metavar="FILE",
                        help="sign the plant link with this passphrase file (give the plant the same "
                             "file: hexsim plant --signing-key FILE); unsigned plant packets are refused")
    parser.add_argument("--mission", metavar="FILE",
                        help="fly FILE (.plan or QGC WPL 110) as soon as the plant answers, "
                             "without a ground station")


def run(args: argparse.Namespace) -> int:
    airframe = load_airframe(args.airframe)
    controller = args.controller or default_controller(airframe)
    check_controller(airframe, controller)
    who = companion_instance(args)
    plant_address = parse_address(f"{DEFAULT_HOST}:{plant_port(who.instance)}" if args.plant is None else args.plant)
    # One sentence now for a bad file, before any socket is opened.
    gains = gains_file.load_gains(args.gains, airframe.kind) if args.gains else {}
    mission = None
    if args.mission:
        from hexlink.mission.files import load_mission

        mission = load_mission(args.mission)
        # Refused here in one sentence, not at the first state: the vehicle checks it again.
        mission_to_waypoints(mission, attitude_items=isinstance(airframe, OmniHexParams))
    # One sentence now for a bad --sensors; the filter is centred where the vehicle's home is.
    navigation = _navigation(args, who.home or (who.default_home if mission is None else mission.home))
    stop = {"now": False}

    def on_signal(signum, frame) -> None:
        stop["now"] = True

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with contextlib.ExitStack() as stack:
            key = None
            if args.signing_key:
                from hexlink.signing import load_signing_key

                key = load_signing_key(args.signing_key)
            gcs = stack.enter_context(open_gcs_link(who.gcs_port, key, args.gcs_bind, system_id=who.system_id,
                                                    push=who.push))
            plant_key = None
            if args.plant_signing_key:
                from hexlink.signing import load_signing_key

                plant_key = load_signing_key(args.plant_signing_key)
            plant = stack.enter_context(open_plant_link(plant_key, system_id=who.system_id))
            # Opened once both ports are ours: a port in use leaves no empty log behind.
            log = stack.enter_context(TlogWriter(args.log)) if args.log else None
            home = who.home or (who.default_home if mission is None else mission.home)
            if mission is not None and who.home is not None:
                mission = dataclasses.replace(mission, home=who.home)  # flown from --home: its items are global
            vehicle = make_vehicle(airframe, home, require_signing=key is not None, system_id=who.system_id)
            gains_file.apply_gains(vehicle.params, gains, f"gains file {args.gains}")
            starter = None
            if mission is not None:
                starter = MissionStarter(vehicle, mission, on_refusal=lambda reason: _stderr(
                    f"hexlink companion: the vehicle refused the mission: {reason}"))
            loop = CompanionLoop.build(vehicle, airframe, controller, airframe_name=args.airframe,
                                       plant_link=plant, plant_address=plant_address, gcs_link=gcs,
                                       log=log, on_state=starter, navigation=navigation)
            host, port = plant_address
            _stderr(f"hexlink companion: instance {who.instance} (system {who.system_id}), {airframe.kind} with "
                    f"{controller}, plant {host}:{port}, ground stations on {gcs.address[0]}:{gcs.address[1]} "
                    "(Ctrl-C to stop)")
            loop.run(lambda: stop["now"])
            _stderr(f"hexlink companion: stopped at t = {loop.core.now_s:.3f} s after "
                    f"{loop.core.states_received} states; GCS link {gcs.counters.bad_packets} bad packets, "
                    f"plant link {plant.counters.bad_packets} bad packets")
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 0


def _navigation(args: argparse.Namespace, home=None):
    """The filter to fly on with ``--state estimate`` (tuned for ``--sensors``, centred on
    ``home``, the vehicle's, PX4's default if None), or None."""
    if args.state != "estimate":
        return None
    from hexlink import sensor_options
    from hexlink.estimation.stage import EstimationStage
    from hexlink.vehicle import DEFAULT_HOME

    return EstimationStage.for_sensors(sensor_options.sensor_spec_from_args(args),
                                       home if home is not None else DEFAULT_HOME, 0.004)
