"""``hexsim plant``: the MAVLink plant server on a UDP port (lockstep or real time).

The first stdout line says where it listens (``--port 0`` takes a free port, and that line
is how ``hexlink sitl`` learns it); notices go to stderr one line each; SIGINT or SIGTERM
stops it with a stats line.

The plant pairs with one companion (``sim.plant``, Pairing): the first valid sender, or
only ``--companion HOST:PORT``; ``--signing-key FILE`` signs the link both ways (the
companion's plant-link endpoint needs the same key).
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import signal
import sys
import time

from hexlink import instances, sensor_options
from hexlink.airframe import load_airframe
from hexlink.errors import UserError
from hexlink.link import DEFAULT_HOST, PLANT_PORT, Address, LinkError, UdpEndpoint, resolve_ipv4
from hexlink.signing import load_signing_key
from sim import aero_options, battery_options, rotor_options
from sim.plant import DEFAULT_HOME, DEFAULT_REPAIR_AFTER_S, PlantServer, serve

__all__ = ["add_arguments", "parse_companion", "parse_home", "run"]

# Nothing is decoded into pymavlink objects: the plant reads HIL_ACTUATOR_CONTROLS through a
# precompiled layout and HEARTBEAT by its id (both CRC-checked by the endpoint).
_DECODE: tuple[int, ...] = ()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--airframe", default="planar-hex",
                        help="planar-hex, omni-hex or a path to an airframe .toml (default: %(default)s)")
    parser.add_argument("--instance", type=int, default=0, metavar="N",
                        help="the plant of vehicle N (hexlink companion --instance N): port 4560+N, "
                             "system id N+1, home 5 N m east of the default one (default: 0)")
    parser.add_argument("--port", type=int, default=None,
                        help=f"UDP port to listen on, 0 for any free one (default: {PLANT_PORT} + the instance)")
    parser.add_argument("--bind", default=DEFAULT_HOST, help="address to listen on (default: %(default)s)")
    parser.add_argument("--lockstep", action="store_true",
                        help="advance time only when the companion has answered the last state")
    parser.add_argument("--speed", type=float, default=None, metavar="F",
                        help="real time times F (default: 1); with --lockstep, at most F times real time "
                             "(default: as fast as the companion answers)")
    parser.add_argument("--drop", type=float, default=0.0, metavar="P",
                        help="lose each datagram in and out with probability P (fault injection)")
    parser.add_argument("--seed", type=int, default=None, metavar="N", help="seed of --drop's draws")
    parser.add_argument("--exit-with-parent", action="store_true",
                        help="stop when the process that started this one ends (hexlink sitl uses it)")
    aero_options.add_arguments(parser)
    rotor_options.add_arguments(parser)
    battery_options.add_arguments(parser)
    sensor_options.add_sensor_options(parser)
    parser.add_argument("--home", default=None, metavar="LAT,LON,ALT",
                        help="geodetic position of NED (0, 0, 0) for HIL_STATE_QUATERNION "
                             "(default: PX4's SITL home, moved 5 m east per instance)")
    link = parser.add_argument_group(
        "companion link",
        "The plant talks to one companion only. By default that is the first source of a valid "
        "HEARTBEAT or accepted controls; every other source is ignored (its datagrams are counted "
        f"and dropped unread) until the companion has been silent for {DEFAULT_REPAIR_AFTER_S:g} s "
        "of wall time, after which the next valid sender takes over (a restarted companion).")
    link.add_argument("--companion", metavar="HOST:PORT", default=None,
                      help="pair only with this address, the one the companion's plant-link socket "
                           "sends from, and never with anyone else (no taking over after silence)")
    link.add_argument("--signing-key", metavar="FILE", default=None,
                      help="MAVLink 2 signing on the plant link: a file holding the passphrase (key = "
                           "its SHA-256, as hexlink's --signing-key); everything the plant sends is "
                           "signed, and packets without a valid signature are counted and ignored")


def parse_home(text: str | None, instance: int = 0) -> tuple[float, float, float]:
    """``LAT,LON,ALT`` (degrees, degrees, metres AMSL) or the instance's default home
    (:func:`hexlink.instances.instance_home`)."""
    if text is None:
        return instances.instance_home(instance, DEFAULT_HOME)
    return instances.parse_home(text)


def parse_companion(text: str | None) -> Address | None:
    """``HOST:PORT`` as the (IPv4 address, port) datagrams from the companion come from."""
    if text is None:
        return None
    host, sep, port = text.rpartition(":")
    try:
        number = int(port) if sep and host else 0
    except ValueError:
        number = 0
    if not 1 <= number <= 65535:
        raise UserError(f"--companion {text!r} is not HOST:PORT with a port 1-65535 (such as 127.0.0.1:14540)")
    try:
        # Compared with datagrams' source addresses, which are numeric IPv4.
        return resolve_ipv4(host, number)
    except LinkError as exc:
        raise UserError(f"--companion {text!r}: {exc}") from None


_PARENT_LOOK_S = 0.1  # how often a plant started --exit-with-parent looks for its parent


def _or_orphaned(should_stop, clock=time.monotonic):
    """``should_stop`` that is also true once the parent process is gone.

    Linux: the kernel sends SIGTERM when the parent dies (PR_SET_PDEATHSIG, set here in the
    child itself, which is safe where a ``preexec_fn`` is not); everywhere: the parent id
    changes when the parent dies, looked at every 0.1 s of ``clock`` (the loop asks on every
    pass, thousands of times a second in lockstep, and a system call each time would cost
    more than the answer is worth).
    """
    parent = os.getppid()
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # no prctl: the parent-id check below still works
            parent = os.getppid()
    next_look = [-math.inf]

    def stop() -> bool:
        if should_stop():
            return True
        now = clock()
        if now < next_look[0]:
            return False
        next_look[0] = now + _PARENT_LOOK_S
        return os.getppid() != parent

    return stop


def _check(args: argparse.Namespace) -> None:
    instances.check_instance(args.instance)
    if args.port is None:
        args.port = instances.plant_port(args.instance)
    if args.speed is not None and not (math.isfinite(args.speed) and args.speed > 0.0):
        raise UserError("--speed must be a positive number")
    if not 0.0 <= args.drop < 1.0:
        raise UserError("--drop must be a probability in [0, 1)")
    if not 0 <= args.port <= 65535:
        raise UserError(f"--port {args.port} is not a UDP port (0-65535)")


def run(args: argparse.Namespace) -> int:
    _check(args)
    airframe = rotor_options.airframe(args, load_airframe(args.airframe))  # --motor-tau
    motor_failures = rotor_options.failures(args)
    home = parse_home(args.home, args.instance)
    if airframe.kind == "omni-hex":
        aero_options.refuse_for_omni(args)
    wind = aero_options.wind(args)
    companion = parse_companion(args.companion)
    battery = battery_options.spec(args, airframe.kind)
    key = None if args.signing_key is None else load_signing_key(args.signing_key)
    speed = 1.0 if args.speed is None else args.speed
    pace = args.speed if args.lockstep else None
    server = PlantServer(airframe, lockstep=args.lockstep, speed=speed, pace=pace, home=home, wind=wind,
                         velocity_product_terms=args.velocity_products, motor_failures=motor_failures,
                         companion=companion, signing_key=key,
                         sensors=None if args.sensors is None else sensor_options.sensor_spec_from_args(args),
                         sensor_seed=sensor_options.sensor_seed(args),
                         gps_outages_s=sensor_options.gps_outages(args), battery=battery)
    # With a key the endpoint verifies every packet and hands unsigned ones on marked
    # (Packet.signed False): the server refuses and counts them.
    server.mav.srcSystem = instances.system_id(args.instance)  # the vehicle's system, as its companion
    endpoint = UdpEndpoint((args.bind, args.port), src_system=server.mav.srcSystem,
                           src_component=server.mav.srcComponent, decode_ids=_DECODE, signing_key=key)
    stop = {"now": False}

    def on_signal(signum, frame) -> None:
        stop["now"] = True

    should_stop = (lambda: stop["now"]) if not args.exit_with_parent else _or_orphaned(lambda: stop["now"])

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    mode = "lockstep" if args.lockstep else f"real time x{speed:g}"
    if pace is not None:
        mode += f" paced at x{pace:g}"
    mode += "".join(f", {option}" for option in aero_options.plant_argv(args) + rotor_options.plant_argv(args)
                                                + sensor_options.plant_argv(args))
    if battery is not None:
        mode += f", battery {battery.cells}S {battery.capacity_ah:g} Ah at {100 * battery.start_soc:g} %"
    if companion is not None:
        mode += f", companion {companion[0]}:{companion[1]} only"
    if key is not None:
        mode += ", signed link"
    host, port = endpoint.address
    print(f"hexsim plant: {airframe.kind}, {mode}, listening on {host}:{port}", flush=True)
    # Keep the startup objects (modules, pymavlink's tables) out of full collections: a full
    # pass over them takes milliseconds, which real time would feel as a stall.
    gc.collect()
    gc.freeze()
    try:
        serve(server, endpoint, should_stop, drop=args.drop, seed=args.seed)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        endpoint.close()
        print(server.stats_line(endpoint), file=sys.stderr, flush=True)
    return 0
