"""A flooding ground station: many datagrams, evenly spread over a time, from one socket.

For the reliability figures (:mod:`sim.flood_figures`), ``hexlink bench`` and the tests: a
separate process, so that the flood costs the companion what it costs it and not the
interpreter lock of the process that measures::

    python -m sim.flood --to 127.0.0.1:14580 --count 20000 --duration 1 \\
        --kinds param_list,mission_list,request_message,garbage

Kinds (:data:`KINDS`), taken in turn: ``param_list`` (PARAM_REQUEST_LIST), ``mission_list``
(MISSION_REQUEST_LIST), ``request_message`` (COMMAND_LONG REQUEST_MESSAGE, the message ids
of :data:`REQUESTED` in turn), ``garbage`` (random bytes, a third of them starting with a
MAVLink 2 magic byte). It sends as system 250, component 190 (not a station the tests
use), and never reads what comes back. The socket is :class:`hexlink.link.UdpEndpoint`'s.
"""

from __future__ import annotations

import argparse
import random
import sys
import time
from collections.abc import Callable, Sequence

from hexlink.link import UdpEndpoint, mavlink, parse_address

__all__ = ["KINDS", "MIXED", "REQUESTED", "flood_datagrams", "main", "send_flood"]

KINDS = ("param_list", "mission_list", "request_message", "garbage")
MIXED = KINDS
REQUESTED = (mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, mavlink.MAVLINK_MSG_ID_HOME_POSITION,
             mavlink.MAVLINK_MSG_ID_ATTITUDE, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)
_SLICE_S = 0.001  # datagrams go out in slices this long apart


def flood_datagrams(kinds: Sequence[str], count: int, seed: int = 0, *, system_id: int = 250,
                    component_id: int = 190) -> list[bytes]:
    """``count`` datagrams of ``kinds`` in turn (see the module docstring), packed once."""
    unknown = [k for k in kinds if k not in KINDS]
    if unknown or not kinds:
        raise ValueError(f"flood kinds are {', '.join(KINDS)}; got {', '.join(kinds) or 'none'}")
    rng = random.Random(seed)
    mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    out: list[bytes] = []
    for k in range(count):
        kind = kinds[k % len(kinds)]
        if kind == "garbage":
            junk = bytes(rng.randrange(256) for _ in range(rng.randrange(8, 200)))
            out.append(b"\xfd" + junk if k % 3 == 0 else junk)
            continue
        if kind == "param_list":
            msg = mav.param_request_list_encode(1, 1)
        elif kind == "mission_list":
            msg = mav.mission_request_list_encode(1, 1, 0)
        else:
            msg_id = REQUESTED[(k // len(kinds)) % len(REQUESTED)]
            msg = mav.command_long_encode(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, msg_id, 0, 0, 0, 0, 0, 0)
        out.append(bytes(msg.pack(mav)))
        mav.seq = (mav.seq + 1) & 0xFF
    return out


def send_flood(datagrams: Sequence[bytes], target: tuple[str, int], duration_s: float, *,
               endpoint: UdpEndpoint | None = None,
               clock: Callable[[], float] = time.monotonic) -> float:
    """Send ``datagrams`` to ``target`` spread evenly over ``duration_s`` (in 1 ms slices;
    all at once if 0); returns the wall time it took."""
    own = endpoint is None
    link = endpoint if endpoint is not None else UdpEndpoint(("127.0.0.1", 0))
    try:
        start = clock()
        total = len(datagrams)
        sent = 0
        while sent < total:
            now = clock()
            due = total if duration_s <= 0.0 else min(total, int(total * (now - start) / duration_s) + 1)
            while sent < due:
                link.send_bytes(datagrams[sent], target)
                sent += 1
            if sent < total:
                # A tool's pacing, not a test's wait: the next slice is due then.
                time.sleep(max(0.0, min(_SLICE_S, start + duration_s * sent / total - clock())))
        return clock() - start
    finally:
        if own:
            link.close()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim.flood", description=__doc__.split("\n\n")[0])
    parser.add_argument("--to", required=True, metavar="HOST:PORT", help="the companion's GCS port")
    parser.add_argument("--count", type=int, default=20000, help="datagrams (default: %(default)s)")
    parser.add_argument("--duration", type=float, default=1.0, metavar="S",
                        help="spread over this many seconds of wall time (default: %(default)s)")
    parser.add_argument("--kinds", default=",".join(MIXED),
                        help=f"comma-separated, taken in turn: {', '.join(KINDS)} (default: all)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--wait", action="store_true",
                        help="pack first, print 'ready' on stdout, send once a line comes on stdin "
                             "(so that a measurement leaves out the start-up and the packing)")
    args = parser.parse_args(argv)
    datagrams = flood_datagrams(tuple(k for k in args.kinds.split(",") if k), args.count, args.seed)
    if args.wait:
        print("ready", flush=True)
        sys.stdin.readline()
    elapsed = send_flood(datagrams, parse_address(args.to), args.duration)
    print(f"sim.flood: {len(datagrams)} datagrams in {elapsed:.3f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
