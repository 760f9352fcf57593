"""``hexlink replay``: fly a recorded flight's plant states through the controller again and
compare its outputs with the ones recorded (determinism and regression, docs/plant-link.md#logs).

The log must be a hexlink flight log (:mod:`hexlink.log_preamble`): its preamble says which
airframe, control law, rate and gains were flown, and its plan markers say what each
controller was rebuilt from. The replay then does what the companion did, in file order:

* every ODOMETRY becomes a :class:`~hexlink.state.VehicleState` by the companion's own
  conversion (:func:`hexlink.plant_link.state_from_odometry` over the wire-order fields);
* every HIL_ACTUATOR_CONTROLS answering a new state time is one controller step on that
  state, after the markers logged since the previous step are applied: a plan marker
  rebuilds the controller (:func:`hexlink.controllers.make_controller`, with the gains in
  force) and its memory (an OFFBOARD marker after an OFFBOARD one retargets it instead,
  keeping its memory: :func:`hexlink.controllers.retarget`, as the companion's
  ``ControllerSlot``); a gains marker swaps the gains, keeping route and memory
  (:func:`hexlink.controllers.with_params`). A re-sent state's re-sent answer (same
  ``time_usec``) is not a step;
* the step's thrusts are normalised as the companion sends them (thrust / thrust_max,
  clipped to the plant's range, NaN -> 0, rounded to float32:
  :func:`hexlink.plant_link.wire_controls`) and compared with the
  recorded ``controls[0..5]``; without a controller (before the first plan, disarmed,
  idle) the expected controls are zeros.

Rotor failures in the log (the companion's COMMAND_LONG MAV_CMD_INJECT_FAILURE to the
plant, logged just before the controls of the step that reported it, docs/plant-link.md)
are handed to the controller at that same step, as the companion core does
(:func:`hexlink.controllers.report_failure`); a failure the controller found by itself
(:mod:`hexlink.control.fault_detection`) is found again here, the detector being part of the
deterministic control step.

Usage from a test::

    from hexlink.replay import replay
    r = replay("flight.tlog")
    assert r.max_abs_control_diff < 1e-6
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from hexlink.airframe import Airframe, AirframeError, load_airframe
from hexlink.controllers import make_controller, plan_memory, report_failure, retarget, with_params
from hexlink.errors import UserError
from hexlink.estimation.sensor_input import CompanionNavigation
from hexlink.estimation.stage import stage_from_tokens
from hexlink.flight_plan import PlanKind
from hexlink.log_preamble import (
    GainsMarker,
    LogDecoder,
    LogSetup,
    PlanMarker,
    PreambleEnd,
    parse_preamble,
)
from hexlink.plant_link import (
    MOTORS,
    ODOMETRY_LAYOUT,
    PLANT_COMPONENT_ID,
    read_motor_injection,
    state_from_odometry,
    wire_controls,
)
from hexlink.sensor_link import HIL_GPS_LAYOUT, HIL_SENSOR_LAYOUT
from hexlink.state import VehicleState
from hexlink.tlog import LogRecord, TlogError, read_tlog

__all__ = [
    "DEFAULT_TOLERANCE",
    "Divergence",
    "ReplayError",
    "ReplayResult",
    "add_arguments",
    "flown_states",
    "replay",
    "run",
]

DEFAULT_TOLERANCE = 1e-6
_INJECT_FAILURE = 420  # MAV_CMD_INJECT_FAILURE
_PLANT_TYPES = ("ODOMETRY", "HIL_ACTUATOR_CONTROLS", "COMMAND_LONG", "HIL_SENSOR", "HIL_GPS")


class ReplayError(TlogError):
    """A hexlink log that cannot be replayed; one sentence naming the file."""


@dataclass(frozen=True)
class Divergence:
    """The first control that differs by more than the tolerance.

    Attributes
    ----------
    time_s : float, plant time of the state (s).
    motor : int, 1..6 (``controls[motor - 1]``).
    recorded, replayed : float, thrust / thrust_max as logged and as replayed (float32).
    """

    time_s: float
    motor: int
    recorded: float
    replayed: float

    def as_dict(self) -> dict:
        return {"time_s": self.time_s, "motor": self.motor,
                "recorded": _json_float(self.recorded), "replayed": _json_float(self.replayed)}


@dataclass(frozen=True)
class ReplayResult:
    """How a replay went.

    Attributes
    ----------
    steps : int, controller steps replayed (distinct answered state times).
    max_abs_control_diff : float, largest |recorded - replayed| over every step and motor
        (thrust fractions; 0.0 for a bit-identical replay, inf if a value was not finite).
    first_divergence : Divergence or None (every difference within the tolerance).
    """

    steps: int
    max_abs_control_diff: float
    first_divergence: Divergence | None

    @property
    def diverged(self) -> bool:
        return self.first_divergence is not None

    def as_dict(self) -> dict:
        """The JSON object ``hexlink replay --json`` prints."""
        return {
            "steps": self.steps,
            "max_abs_control_diff": _json_float(self.max_abs_control_diff),
            "first_divergence": (None if self.first_divergence is None
                                 else self.first_divergence.as_dict()),
        }


def _json_float(value: float) -> float | None:
    return value if math.isfinite(value) else None


# --------------------------------------------------------------------------------------
# The replay


class _Replayer:
    """The companion's control steps over a log's records, and the comparison.

    ``on_step(truth, flown, flying)``, if given, is called at every step with the plant's
    state, the state flown on (the filter's estimate in estimate mode, else the same) and
    whether a controller flew; ``control=False`` leaves the controllers unstepped (no
    comparison: only the states are wanted, :func:`flown_states`)."""

    def __init__(self, name: str, tolerance: float,
                 on_step: Callable[[VehicleState, VehicleState, bool], None] | None = None,
                 control: bool = True):
        self.name = name
        self.tolerance = tolerance
        self.on_step = on_step
        self.control = control
        self.truth: VehicleState | None = None  # the plant's state of the latest ODOMETRY
        self.decoder = LogDecoder()
        self.setup: LogSetup | None = None
        self.airframe: Airframe | None = None
        self.controller = None
        self.memory = None
        self.pending: list = []  # markers logged since the last step
        self.built_kind: str | None = None  # the last plan marker's kind (OFFBOARD retargets)
        self.injections: list[tuple[int, float]] = []  # failures sent to the plant since the last step
        self.state: tuple[int, VehicleState] | None = None  # latest (time_us, state)
        self.answered_us: int | None = None
        self.steps = 0
        self.max_diff = 0.0
        self.divergence: Divergence | None = None
        self._airframes: dict[str, Airframe] = {}
        # Estimate mode: the companion's filter and the samples of the datagram being read.
        self.navigation: CompanionNavigation | None = None
        self.samples: tuple[tuple | None, tuple | None] = (None, None)

    def feed(self, msg) -> None:
        kind = msg.get_type()
        if kind == "ODOMETRY":
            self._take_samples()  # the previous datagram's
            self._on_state(msg)
        elif kind == "HIL_ACTUATOR_CONTROLS":
            self._take_samples()
            self._on_answer(msg)
        elif kind == "COMMAND_LONG":
            self._on_command(msg)
        elif kind == "HIL_SENSOR" and self.navigation is not None:
            self.samples = (HIL_SENSOR_LAYOUT.unpack(bytes(msg.get_msgbuf())), self.samples[1])
        elif kind == "HIL_GPS" and self.navigation is not None:
            self.samples = (self.samples[0], HIL_GPS_LAYOUT.unpack(bytes(msg.get_msgbuf())))
        else:
            events = self.decoder.feed(msg)
            for event in events:
                if isinstance(event, PreambleEnd) and self.navigation is None:
                    self._start_navigation(event.setup)
            self.pending += events

    def _start_navigation(self, setup: LogSetup) -> None:
        """An estimate-mode log: the companion's filter, rebuilt from the preamble, takes
        every state's samples from the first state on, as the companion did."""
        if setup.options.get("state", "truth") == "estimate" and setup.home is None:
            raise ReplayError(f"{self.name} was flown on an estimate but its preamble gives no home, "
                              "the filter's origin")
        try:
            stage = stage_from_tokens(setup.options, setup.home or (0.0, 0.0, 0.0))
        except (KeyError, ValueError):
            raise ReplayError(f"{self.name} was flown on an estimate whose filter settings its "
                              "preamble does not give in full") from None
        if stage is not None:
            self.navigation = CompanionNavigation(stage)

    def _take_samples(self) -> None:
        """The samples of the datagram just read through the filter (estimate mode): the
        state flown on is the estimate, at the state's time (the companion core's order)."""
        sensor, gps = self.samples
        if self.navigation is None or sensor is None:
            return
        self.samples = (None, None)
        if self.state is None or self.state[0] == self.answered_us:
            return  # a re-sent state: its samples are in the filter already
        estimate = self.navigation.on_samples(sensor, gps)
        self.state = None if estimate is None else (self.state[0], estimate)

    def _on_state(self, msg) -> None:
        fields = ODOMETRY_LAYOUT.unpack(bytes(msg.get_msgbuf()))
        state = state_from_odometry(fields)
        if state is not None:  # the companion neither steps nor answers a non-finite state
            self.state = (fields[0], state)
            self.truth = state

    def _on_command(self, msg) -> None:
        """The companion's failure injection to the plant, sent the first time (confirmation
        0): the controller learnt of it at the step whose controls follow."""
        if (msg.command == _INJECT_FAILURE and msg.target_component == PLANT_COMPONENT_ID
                and msg.confirmation == 0):
            injection = read_motor_injection((msg.param1, msg.param2, msg.param3, msg.param4))
            if not isinstance(injection, str):
                self.injections.append((injection.rotor, injection.effectiveness))

    def _on_answer(self, msg) -> None:
        time_us = msg.time_usec
        if time_us == self.answered_us:
            return  # the same answer re-sent to a re-sent state: not a step
        if self.state is None or self.state[0] != time_us:
            raise ReplayError(f"{self.name} has controls for t = {time_us / 1e6:.6f} s but no "
                              "plant state at that time before them; replay needs both")
        state = self.state[1]
        self._apply_markers(state)
        for rotor, effectiveness in self.injections:  # as the companion core's _report_failures
            self.memory = report_failure(self.controller, self.memory, rotor, effectiveness, state.time_s)
        self.injections.clear()
        if self.on_step is not None and self.truth is not None:
            self.on_step(self.truth, state, self.controller is not None)
        if self.control:
            self._compare(state, [float(c) for c in msg.controls[:MOTORS]])
        else:
            self.steps += 1
        self.answered_us = time_us

    # -- markers -------------------------------------------------------------------------

    def _apply_markers(self, state: VehicleState) -> None:
        for event in self.pending:
            if isinstance(event, PreambleEnd):
                self._use_setup(event.setup)
            elif isinstance(event, PlanMarker):
                self._rebuild(event, state)
            elif isinstance(event, GainsMarker) and self.controller is not None:
                self.controller = with_params(self.controller, event.setup.params)
        self.pending.clear()

    def _use_setup(self, setup: LogSetup) -> None:
        self.setup = setup
        self.airframe = self._airframe(setup)

    def _airframe(self, setup: LogSetup) -> Airframe:
        """The companion's airframe model: the named airframe with the rotor time constant
        the preamble gives (the controllers' feed-forward uses it)."""
        name, tau = setup.airframe, setup.motor_tau_s
        key = f"{name} {tau!r}"
        if key not in self._airframes:
            try:
                airframe = load_airframe(name)
            except AirframeError as exc:
                raise ReplayError(f"{self.name} was flown with airframe {name!r}, which cannot be "
                                  f"loaded here: {exc}") from None
            self._airframes[key] = dataclasses.replace(airframe, motor_time_constant_s=tau)
        return self._airframes[key]

    def _rebuild(self, marker: PlanMarker, state: VehicleState) -> None:
        """What the companion core's ``_rebuild`` did: a new route and memory, or no controller."""
        setup = marker.setup or self.setup
        if setup is None:
            raise ReplayError(f"{self.name} has a plan marker before its preamble")
        previous_kind, self.built_kind = self.built_kind, marker.kind
        if (marker.kind == previous_kind == PlanKind.OFFBOARD and marker.armed
                and len(marker.waypoints) == 1 and self.controller is not None):
            self.controller, self.memory = retarget(self.controller, self.memory, marker.waypoints[0], state)
            return
        if not marker.armed or marker.kind == "idle":
            self.controller = self.memory = None
            return
        airframe = self.airframe = self._airframe(setup)
        try:
            self.controller = make_controller(airframe, setup.controller, marker.start_ned_m,
                                              marker.waypoints, setup.control_period_s,
                                              setup.params)
        except (ValueError, UserError) as exc:  # a bad route, or a controller this registry lacks
            raise ReplayError(f"{self.name}: the controller of plan epoch {marker.epoch} cannot be "
                              f"rebuilt: {exc}") from None
        self.memory = plan_memory(self.controller, state, self.memory)

    # -- the step ------------------------------------------------------------------------

    def _compare(self, state: VehicleState, recorded: list[float]) -> None:
        if self.controller is None:
            replayed = [0.0] * MOTORS
        else:
            thrusts, self.memory, _ = self.controller.step(state, self.memory)
            replayed = wire_controls(thrusts, self.airframe)
        self.steps += 1
        diffs = [abs(r - p) if math.isfinite(r) else math.inf for r, p in zip(recorded, replayed)]
        worst = max(range(MOTORS), key=diffs.__getitem__)
        self.max_diff = max(self.max_diff, diffs[worst])
        if self.divergence is None and diffs[worst] > self.tolerance:
            self.divergence = Divergence(state.time_s, worst + 1, recorded[worst], replayed[worst])

    def result(self) -> ReplayResult:
        return ReplayResult(self.steps, self.max_diff, self.divergence)


def _read_records(path: Path) -> list[LogRecord]:
    """Every record replay reads; a damaged log is refused (a lost record would show up as
    a divergence that is not the controller's)."""
    reader = read_tlog(path, types=_PLANT_TYPES + LogDecoder.message_types)
    records = list(reader)
    if reader.truncated_at is not None:
        raise ReplayError(f"{path} is truncated at byte {reader.truncated_at} (a cut-off log), "
                          "and replay needs every record of the flight")
    if reader.skipped_bytes or reader.bad_crc:
        damage = f"{reader.bad_crc} bad checksums, {reader.skipped_bytes} bytes skipped"
        raise ReplayError(f"{path} is damaged ({damage}), and replay needs every record of "
                          "the flight")
    return records


def flown_states(path: str | Path, on_step: Callable[[VehicleState, VehicleState, bool], None]) -> int:
    """Call ``on_step(truth, flown, flying)`` at every control step of the hexlink log at
    ``path``, as replay meets them (the controllers are not stepped): the plant's state, the
    state the companion flew on (in an estimate-mode log the filter's estimate, rebuilt from
    the logged samples exactly as in flight) and whether a controller flew. Returns the
    number of steps. Raises as :func:`replay` does."""
    path = Path(path)
    records = _read_records(path)
    parse_preamble(records, name=str(path))
    replayer = _Replayer(str(path), DEFAULT_TOLERANCE, on_step, control=False)
    for _, msg in records:
        replayer.feed(msg)
    return replayer.steps


def replay(path: str | Path, *, tolerance: float = DEFAULT_TOLERANCE) -> ReplayResult:
    """Replay the hexlink flight log at ``path`` (module docstring) and compare.

    Parameters
    ----------
    path : the ``.tlog``.
    tolerance : float, largest |recorded - replayed| thrust fraction that is not a
        divergence (default 1e-6; float32 resolution near 1 is 6e-8).

    Raises
    ------
    TlogError
        The file is missing, not a telemetry log, truncated or damaged.
    NotAHexlinkLog
        The log has no hexlink preamble (another autopilot's, or an old companion's).
    ReplayError
        The log cannot be replayed (an unknown airframe, an answer without its state).
    """
    if not (math.isfinite(tolerance) and tolerance >= 0.0):
        raise ValueError(f"the tolerance must be a finite number >= 0, not {tolerance!r}")
    path = Path(path)
    records = _read_records(path)
    parse_preamble(records, name=str(path))  # says "not a hexlink flight log" in one sentence
    replayer = _Replayer(str(path), tolerance)
    for _, msg in records:
        replayer.feed(msg)
    return replayer.result()


# --------------------------------------------------------------------------------------
# Command line


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``hexlink replay``."""
    parser.add_argument("log", type=Path, help="hexlink flight log (.tlog) to replay")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON object")
    parser.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE, metavar="X",
                        help="largest control difference (thrust fraction) that is not a "
                             f"divergence (default {DEFAULT_TOLERANCE:g})")


def _summary(path: Path, result: ReplayResult, tolerance: float) -> str:
    head = (f"{path}: {result.steps} steps replayed, max control difference "
            f"{result.max_abs_control_diff:.3g} (tolerance {tolerance:g})")
    d = result.first_divergence
    if d is None:
        return head + ": the controller reproduces the log"
    return (head + f": diverged at t = {d.time_s:.3f} s, motor {d.motor}: "
            f"recorded {d.recorded:.7g}, replayed {d.replayed:.7g}")


def run(args: argparse.Namespace) -> int:
    """``hexlink replay LOG [--json] [--tolerance X]``: 0 reproduced, 1 diverged."""
    if not (math.isfinite(args.tolerance) and args.tolerance >= 0.0):
        raise UserError(f"--tolerance must be a number >= 0, not {args.tolerance:g}")
    result = replay(args.log, tolerance=args.tolerance)
    if args.json:
        print(json.dumps(result.as_dict()))
    else:
        print(_summary(args.log, result, args.tolerance), file=sys.stdout)
    return 1 if result.diverged else 0
