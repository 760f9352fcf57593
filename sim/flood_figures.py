"""The README's reliability figures: a hover at 5 m while a ground station floods the link.

``python -m sim.flood_figures [--json] [--quick] [--case NAME ...]`` runs each case of
:data:`CASES` on a fresh served SITL pair (:func:`sim.sitl.serve_sitl` in a thread of this
process, the plant in its own, as ``hexlink bench`` runs it), takes off to 5 m with a
pymavlink ground station (:class:`hexlink.gcs_client.GcsClient`), waits for the hover to
settle, then floods the GCS port from a third process (:mod:`sim.flood`) and watches:

* the companion's worst control-period lateness (and its 99.9 % quantile) over the flood
  and the seconds after it (:class:`hexlink.companion.loop.CompanionLoop`), and the same
  over a quiet stretch of the hover before it, for comparison;
* the largest height change from the hover height, from the companion's own trace of the
  plant's states (every control period), during and after the flood, and before it;
* motor cuts the plant reports (its stderr), "Vehicle state lost" and flood STATUSTEXTs
  the ground station receives, states skipped, and the core's ground-station counters.

Wall-clock figures depend on the machine and on what else runs on it; a shared machine
moves them.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import subprocess
import sys
import threading
import time
from array import array
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from hexlink.airframe import PlanarHexParams
from hexlink.gcs_client import GcsClient
from hexlink.link import UdpEndpoint, free_udp_port, mavlink
from sim.flood import MIXED

__all__ = ["CASES", "FloodCase", "hover_under_flood", "main", "take_off"]

_HOVER_M = 5.0
_SETTLE_S = 2.0  # sim s of quiet hover measured before the flood
_AFTER_S = 3.0  # sim s watched after the flood


@dataclass(frozen=True)
class FloodCase:
    """One row: ``count`` datagrams of ``kinds`` in ``duration_s`` of wall time at ``speed``.
    ``nowhere``: the control experiment, the same flood sent to a socket of this process
    that never reads it, so that what the flood costs the machine (the sender, the kernel)
    shows apart from what it costs the companion."""

    name: str
    speed: float
    count: int
    duration_s: float
    kinds: tuple[str, ...]
    nowhere: bool = False


CASES = (
    FloodCase("burst300_x5", 5.0, 300, 0.05, ("param_list",)),
    FloodCase("mixed20000_x1", 1.0, 20000, 1.0, MIXED),
    FloodCase("mixed20000_x5", 5.0, 20000, 1.0, MIXED),
    FloodCase("params20000_x5", 5.0, 20000, 1.0, ("param_list",)),
    FloodCase("control_mixed20000_x1", 1.0, 20000, 1.0, MIXED, nowhere=True),
    FloodCase("control_mixed20000_x5", 5.0, 20000, 1.0, MIXED, nowhere=True),
)


def _wait(condition: Callable[[], object], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    tick = threading.Event()
    while not condition():
        if time.monotonic() > deadline:
            raise RuntimeError(f"timed out after {timeout_s:g} s waiting for {what}")
        tick.wait(0.01)


class _Trace:
    """The companion's ``on_step`` hook: (sim time, down, vertical speed) of every state,
    in arrays of floats (no objects for the garbage collector to walk in the companion's
    thread, which would show in its lateness)."""

    def __init__(self) -> None:
        self._t = array("d")
        self._down = array("d")
        self._vd = array("d")

    def __call__(self, record) -> None:
        s = record.state
        self._down.append(s.position_ned_m[2])
        self._vd.append(s.velocity_ned_mps[2])
        self._t.append(s.time_s)  # last: a reader that sees the time sees the rest

    @property
    def time_s(self) -> float:
        return self._t[-1] if self._t else 0.0

    def since(self, t0: float, t1: float = math.inf) -> list[tuple[float, float, float]]:
        # From the end: the caller polls while the companion's thread appends (and both
        # want the interpreter lock), so a poll must not walk the whole trace.
        t = self._t
        n = k = len(t)
        while k > 0 and t[k - 1] >= t0:
            k -= 1
        return [(t[i], self._down[i], self._vd[i]) for i in range(k, n) if t[i] <= t1]

    def hovering(self) -> bool:
        recent = self.since(self.time_s - 0.5)
        return (len(recent) > 10 and recent[0][0] <= self.time_s - 0.45
                and all(abs(d + _HOVER_M) < 0.02 and abs(v) < 0.02 for _, d, v in recent))


def hover_under_flood(case: FloodCase, *, settle_s: float = _SETTLE_S, after_s: float = _AFTER_S) -> dict:
    """Fly ``case`` (module docstring) and return its figures."""
    from sim.sitl import SitlOptions, serve_sitl

    port = free_udp_port()
    plant_lines: list[str] = []
    trace = _Trace()
    stop = threading.Event()
    ready = threading.Event()
    box: dict = {}
    errors: list[BaseException] = []

    def on_loop(loop) -> None:
        loop.core.on_step = trace
        box["loop"] = loop
        ready.set()

    def serve() -> None:
        try:
            serve_sitl(PlanarHexParams(), "planar-hex", "path",
                       SitlOptions(lockstep=False, speed=case.speed, gcs_port=port, plant_lines=plant_lines.append),
                       stop.is_set, on_loop=on_loop)
        except BaseException as exc:  # noqa: BLE001 - reported by the caller's thread
            errors.append(exc)
            ready.set()

    server = threading.Thread(target=serve, name="flood-sitl", daemon=True)
    server.start()
    try:
        _wait(ready.is_set, 30.0, "the SITL pair")
        if errors:
            raise errors[0]
        loop = box["loop"]
        core = loop.core
        with GcsClient(("127.0.0.1", port)) as gcs:
            gcs.connect(timeout_s=30.0)
            take_off(gcs)
            _wait(trace.hovering, 60.0 / min(case.speed, 5.0) + 30.0, "the hover at 5 m")
            quiet_from = trace.time_s
            loop.reset_figures()
            skipped0, states0 = core.skipped_states, core.states_received
            _wait(lambda: trace.time_s >= quiet_from + settle_s, 60.0, "the quiet hover")
            quiet = {"worst": loop.worst_control_lateness_s, "p999": loop.lateness_quantile_s(0.999),
                     "busy": loop.worst_control_busy_s,
                     "skipped": core.skipped_states - skipped0, "states": core.states_received - states0}
            quiet_to = trace.time_s
            reference = _mean([d for _, d, _ in trace.since(quiet_to - 1.0, quiet_to)])
            quiet_change = max(abs(d - reference) for _, d, _ in trace.since(quiet_from, quiet_to))
            before = {"skipped": core.skipped_states, "states": core.states_received, "shed": core.gcs_shed, "flood": core.gcs_flood_messages, "dropped": core.gcs_dropped,
                          "deferred": core.gcs_deferred, "lists": core.param_lists, "cuts": _cuts(plant_lines)}
            texts_before = len(gcs.statustexts)
            with contextlib.ExitStack() as stack:
                target = port
                if case.nowhere:
                    target = stack.enter_context(UdpEndpoint(("127.0.0.1", 0))).address[1]
                flooder = stack.enter_context(subprocess.Popen(
                    [sys.executable, "-m", "sim.flood", "--to", f"127.0.0.1:{target}", "--count", str(case.count),
                     "--duration", repr(case.duration_s), "--kinds", ",".join(case.kinds), "--wait"],
                    stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE))
                assert flooder.stdin is not None and flooder.stdout is not None
                if flooder.stdout.readline().strip() != b"ready":
                    raise RuntimeError("the flooding ground station did not start")
                loop.reset_figures()
                flood_from = trace.time_s
                flooder.stdin.write(b"go\n")
                flooder.stdin.flush()
                _, flooder_err = flooder.communicate(timeout=120.0)
                if flooder.returncode != 0:
                    raise RuntimeError(f"the flooding ground station failed: {flooder_err.decode(errors='replace')}")
            flood_to = trace.time_s
            _wait(lambda: trace.time_s >= flood_to + after_s, 120.0, "the hover after the flood")
            flooded = trace.since(flood_from)
            figures = {
                "case": case.name, "speed": case.speed, "datagrams": case.count, "nowhere": case.nowhere,
                "flood_wall_s": case.duration_s, "kinds": list(case.kinds),
                "worst_control_lateness_ms": round(loop.worst_control_lateness_s * 1e3, 2),
                "control_lateness_p999_ms": round(loop.lateness_quantile_s(0.999) * 1e3, 1),
                "worst_control_busy_ms": round(loop.worst_control_busy_s * 1e3, 2),
                "quiet_worst_control_lateness_ms": round(quiet["worst"] * 1e3, 2),
                "quiet_worst_control_busy_ms": round(quiet["busy"] * 1e3, 2),
                "quiet_control_lateness_p999_ms": round(quiet["p999"] * 1e3, 1),
                "control_period_wall_ms": round(4.0 / case.speed, 2),
                "height_change_cm": round(max(abs(d - reference) for _, d, _ in flooded) * 100.0, 2),
                "quiet_height_change_cm": round(quiet_change * 100.0, 2),
                "skipped_states": core.skipped_states - before["skipped"],
                "states": core.states_received - before["states"],
                "quiet_skipped_states": quiet["skipped"],
                "quiet_states": quiet["states"],
                "motor_cuts": _cuts(plant_lines) - before["cuts"],
                "gcs_datagrams_read": loop.gcs_datagrams,
                "gcs_budget_cuts": loop.gcs_budget_cuts,
                "gcs_flood_messages": core.gcs_flood_messages - before["flood"],
                "gcs_shed": core.gcs_shed - before["shed"],
                "gcs_deferred": core.gcs_deferred - before["deferred"],
                "gcs_dropped": core.gcs_dropped - before["dropped"],
                "param_lists": core.param_lists - before["lists"],
                "flooder": flooder_err.decode(errors="replace").strip(),
            }
            gcs.receive(lambda m: False, 1.0)  # what came meanwhile, for its STATUSTEXTs
            texts = gcs.statustexts[texts_before:]
            figures["state_lost_reports"] = sum("Vehicle state lost" in t for t in texts)
            figures["flood_reports"] = sum(t.startswith("GCS flood from") for t in texts)
            return figures
    finally:
        stop.set()
        server.join(timeout=15.0)


def take_off(gcs: GcsClient) -> None:
    """Arm (again while the vehicle has no state yet) and take off to MIS_TAKEOFF_ALT."""
    deadline = time.monotonic() + 20.0
    while True:
        result, reason = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,))
        if result == mavlink.MAV_RESULT_ACCEPTED:
            break
        if time.monotonic() > deadline:
            raise RuntimeError(f"the vehicle did not arm: {reason}")
        gcs.receive(lambda m: m.get_type() == "SYS_STATUS", 1.0)
    result, reason = gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, math.nan, math.nan, math.nan, math.nan))
    if result != mavlink.MAV_RESULT_ACCEPTED:
        raise RuntimeError(f"the vehicle did not take off: {reason}")


def _cuts(lines: Sequence[str]) -> int:
    return sum("motors cut" in line for line in lines)


def _mean(values: Sequence[float]) -> float:
    return sum(values) / len(values)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim.flood_figures", description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true", help="one JSON object per case")
    parser.add_argument("--quick", action="store_true", help="a tenth of the datagrams (a smoke run)")
    parser.add_argument("--case", action="append", choices=[c.name for c in CASES],
                        help="run only this case (repeatable)")
    args = parser.parse_args(argv)
    for case in CASES:
        if args.case and case.name not in args.case:
            continue
        if args.quick:
            case = FloodCase(case.name, case.speed, max(30, case.count // 10), case.duration_s, case.kinds,
                             case.nowhere)
        with contextlib.redirect_stdout(sys.stderr):
            figures = hover_under_flood(case)
        if args.json:
            print(json.dumps(figures), flush=True)
        else:
            print(f"{case.name}: " + ", ".join(f"{k} {v}" for k, v in figures.items() if k != "case"), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
