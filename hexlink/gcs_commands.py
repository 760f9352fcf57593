"""The ground-station subcommands: ``hexlink mission upload|download|clear``, ``arm``,
``start``, ``hold`` and ``land``.

One module serves all five: :func:`add_arguments` sees which command it is setting up from
the parser's ``prog`` ("hexlink arm"), and :func:`run` dispatches on ``args.command``,
which :func:`hexlink.cli_support.run_cli` sets. Each command is a real MAVLink client
(:class:`hexlink.gcs_client.GcsClient`); a silent vehicle ends it with one sentence and
exit status 2, as does a refusal (with the vehicle's own reason).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink2

from hexlink.errors import UserError
from hexlink.gcs_client import DEFAULT_VEHICLE, GcsClient, parse_address, result_name
from hexlink.mission.files import PLAN_SUFFIXES, WPL_SUFFIXES, load_mission, save_mission
from hexlink.mission.items import Mission
from hexlink.signing import load_signing_key

__all__ = ["COMMAND_NAMES", "add_arguments", "run"]

COMMAND_NAMES = ("mission", "arm", "start", "hold", "land")
_DEFAULT_TO = f"{DEFAULT_VEHICLE[0]}:{DEFAULT_VEHICLE[1]}"
_AUTO_MISSION, _AUTO_LOITER = 4, 3  # PX4 AUTO sub modes


def _connection_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--to", default=_DEFAULT_TO, metavar="HOST:PORT",
                        help=f"the companion's GCS link (default {_DEFAULT_TO})")
    parser.add_argument("--timeout", type=float, default=5.0, metavar="S",
                        help="seconds to wait for the vehicle's first HEARTBEAT (default 5)")
    parser.add_argument("--signing-key", metavar="FILE",
                        help="sign everything sent with the key made from FILE's passphrase")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the subcommand ``parser`` is for (the last word of its ``prog``)."""
    name = parser.prog.split()[-1]
    if name == "mission":
        actions = parser.add_subparsers(dest="action", metavar="ACTION")
        actions.required = True
        upload = actions.add_parser("upload", help="send a .plan or QGC WPL file to the vehicle")
        upload.add_argument("file", metavar="FILE", help="mission file (.plan, .waypoints, .txt)")
        _connection_options(upload)
        download = actions.add_parser("download", help="save the vehicle's mission to a file")
        download.add_argument("-o", "--output", required=True, metavar="FILE",
                              help="where to write it; .plan or .waypoints chooses the format")
        _connection_options(download)
        clear = actions.add_parser("clear", help="delete the vehicle's mission")
        _connection_options(clear)
        return
    _connection_options(parser)
    if name == "start":
        parser.add_argument("--from", dest="first", type=int, metavar="SEQ",
                            help="start at item SEQ (MISSION_START); without it the mission "
                                 "starts or resumes at its current item (AUTO.MISSION)")


def run(args: argparse.Namespace) -> int:
    """Run the subcommand named by ``args.command``."""
    runner = {
        "mission": _mission,
        "arm": _arm,
        "start": _start,
        "hold": _hold,
        "land": _land,
    }[args.command]
    return runner(args)


@contextmanager
def _connected(args: argparse.Namespace) -> Iterator[GcsClient]:
    """A client that has heard the vehicle's HEARTBEAT (options are checked first)."""
    address = parse_address(args.to)
    key = load_signing_key(args.signing_key) if args.signing_key else None
    with GcsClient(address, signing_key=key) as client:
        client.connect(args.timeout)
        yield client


def _refused(what: str, result: int, reason: str | None) -> UserError:
    detail = f": {reason}" if reason else ""
    return UserError(f"the vehicle refused to {what} ({result_name(result)}){detail}")


def _command(client: GcsClient, what: str, command: int, params=()) -> None:
    result, reason = client.command(command, params)
    if result != mavlink2.MAV_RESULT_ACCEPTED:
        raise _refused(what, result, reason)


def _set_mode(client: GcsClient, what: str, sub_mode: int) -> None:
    result, reason = client.set_mode(sub_mode)
    if result != mavlink2.MAV_RESULT_ACCEPTED:
        raise _refused(what, result, reason)


def _arm(args: argparse.Namespace) -> int:
    with _connected(args) as client:
        _command(client, "arm", mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))
    print(f"armed ({args.to})")
    return 0


def _start(args: argparse.Namespace) -> int:
    with _connected(args) as client:
        if args.first is None:
            _set_mode(client, "start the mission", _AUTO_MISSION)
            print("mission started or resumed (AUTO.MISSION)")
        else:
            _command(client, "start the mission", mavlink2.MAV_CMD_MISSION_START,
                     (float(args.first), 0.0))
            print(f"mission started at item {args.first} (AUTO.MISSION)")
    return 0


def _hold(args: argparse.Namespace) -> int:
    with _connected(args) as client:
        _set_mode(client, "hold", _AUTO_LOITER)
    print("holding (AUTO.LOITER)")
    return 0


def _land(args: argparse.Namespace) -> int:
    nan = float("nan")  # NAV_LAND's "here": hexlink lands where the vehicle is
    with _connected(args) as client:
        _command(client, "land", mavlink2.MAV_CMD_NAV_LAND, (nan,) * 7)
    print("landing (AUTO.LAND)")
    return 0


def _mission(args: argparse.Namespace) -> int:
    if args.action == "upload":
        return _upload(args)
    if args.action == "download":
        return _download(args)
    with _connected(args) as client:
        client.clear_mission()
    print(f"mission cleared ({args.to})")
    return 0


def _upload(args: argparse.Namespace) -> int:
    path = args.file
    mission = load_mission(path)
    tty = sys.stderr.isatty()

    def progress(sent: int, total: int) -> None:
        if tty:
            print(f"\ruploading {Path(path).name}: {sent}/{total} items", end="",
                  file=sys.stderr, flush=True)

    with _connected(args) as client:
        try:
            client.upload_mission(mission.items, progress)
        finally:
            if tty:
                print(file=sys.stderr)
    print(f"uploaded {len(mission.items)} items from {path} to {args.to}")
    return 0


def _download(args: argparse.Namespace) -> int:
    output = args.output
    suffix = Path(output).suffix.lower()
    if suffix not in PLAN_SUFFIXES | WPL_SUFFIXES:
        raise UserError(f"{output} has extension '{suffix}', which names no mission format "
                        "(use .plan or .waypoints)")
    with _connected(args) as client:
        items = client.download_mission()
        home = client.home()
    save_mission(Mission(items, home), output)
    print(f"downloaded {len(items)} items from {args.to} to {output}")
    return 0
