"""In-process runner: a plant and a hexlink controller in one loop, no sockets.

The one place where ``sim`` uses hexlink's controllers (DESIGN.md section 2). Physics runs
RK4 at ``physics_rate_hz``; the controller runs every ``physics_rate_hz / control_rate_hz``
physics steps on the state at that instant and its thrusts are held in between, exactly as
the lockstep SITL pair does over UDP.

Two airframes share one loop (:func:`_fly`): :func:`fly_planar` (seed 000) and
:func:`fly_omni` (seed 001). What differs between them (the plant's step, how a state is
read, what counts as divergence, what a sample records) arrives as a :class:`_PlantHooks`.

A run ends with a :class:`RunStatus` and the reason in words, as rotorpy's runs do.
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from hexlink.airframe import OmniHexParams, PlanarHexParams
from hexlink.control.omni import DEFAULT_ATTITUDE_TOLERANCE_RAD, OmniController
from hexlink.control.planar import PlanarController
from hexlink.control.route import Route, build_route
from hexlink.geometry import quat_to_euler
from hexlink.metrics import OffsetSummary, polyline_distance, summarize_offsets
from hexlink.mission.items import Waypoint
from hexlink.state import VehicleState
from sim import omni_hex, planar_hex
from sim.noise import CommandNoise
from sim.segments import SegmentMetrics, segment_bounds, segment_metrics
from sim.wind import CALM, Wind

__all__ = [
    "NEGATIVE_THRUST_TOLERANCE_N",
    "RunConfig",
    "RunResult",
    "RunStatus",
    "Trace",
    "fly_omni",
    "fly_planar",
    "negative_thrust_fraction",
    "trace_segments",
]


class RunStatus(enum.Enum):
    COMPLETED = "completed"
    DIVERGED = "diverged"
    STUCK = "stuck"
    TIMEOUT = "timeout"


@dataclass(frozen=True)
class RunConfig:
    """How a run is set up: rates, limits, disturbances.

    ``plant_mass_scale`` / ``plant_inertia_scale`` scale the plant's truth against the
    controller's model (model mismatch), for both airframes. ``max_tilt_rad`` is the
    planar airframe's divergence test; the omni airframe may fly at any attitude, so it
    diverges on ``max_speed_mps`` or ``max_body_rate_radps`` instead.
    """

    physics_rate_hz: int = 1000
    control_rate_hz: int = 250
    max_time_s: float | None = None  # None: from the route length
    stuck_after_s: float = 60.0  # no waypoint reached for this long
    max_tilt_rad: float = math.radians(85.0)
    wind: Wind = CALM
    noise_seed: int | None = None
    velocity_product_terms: bool = False
    plant_mass_scale: float = 1.0
    plant_inertia_scale: float = 1.0
    sample_rate_hz: float = 50.0  # offset samples (fixed rate, DESIGN.md section 7)
    max_speed_mps: float = 50.0  # omni-hex: faster than this is a blow-up
    max_body_rate_radps: float = 50.0  # omni-hex: spinning faster than this is a blow-up


@dataclass
class Trace:
    """What a run recorded at the control rate, for plots and tests (NED, SI).

    The first five lists are filled for every airframe. The rest are omni-hex only (empty
    for planar runs): attitude quaternion (w, x, y, z, body to NED), the commanded item's
    pose, the wrench eq. 29 asked for (FRD) and the allocation's scale factor.
    """

    time_s: list[float] = field(default_factory=list)
    position_ned_m: list[tuple[float, float, float]] = field(default_factory=list)
    euler_rad: list[tuple[float, float, float]] = field(default_factory=list)
    thrusts_n: list[list[float]] = field(default_factory=list)
    target_index: list[int] = field(default_factory=list)
    quaternion: list[tuple[float, float, float, float]] = field(default_factory=list)
    goal_position_ned_m: list[tuple[float, float, float]] = field(default_factory=list)
    goal_quaternion: list[tuple[float, float, float, float]] = field(default_factory=list)
    force_body_n: list[tuple[float, float, float]] = field(default_factory=list)
    torque_body_nm: list[tuple[float, float, float]] = field(default_factory=list)
    allocation_scale: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class RunResult:
    """How a run went. ``airframe``, ``segments`` and ``negative_thrust_fraction`` are set
    by :func:`fly_omni` only; planar results keep their fields and JSON exactly."""

    status: RunStatus
    reason: str
    flight_time_s: float
    waypoints_reached: int
    waypoints_total: int
    offset: OffsetSummary | None
    thrust_min_n: float
    thrust_max_n: float
    wall_s: float
    sim_time_s: float
    route: Route
    trace: Trace
    airframe: str = "planar-hex"
    segments: tuple[SegmentMetrics, ...] | None = None
    negative_thrust_fraction: float | None = None

    @property
    def realtime_factor(self) -> float:
        return self.sim_time_s / self.wall_s if self.wall_s > 0 else math.inf

    def summary_dict(self) -> dict:
        """The object ``hexsim run --json`` prints (issue: flight core, item 7; issue 3 adds
        ``negative_thrust_fraction`` and ``segments`` for the omni airframe)."""
        out = {
            "status": self.status.value,
            "reason": self.reason,
            "flight_time_s": round(self.flight_time_s, 4),
            "waypoints_reached": self.waypoints_reached,
            "waypoints_total": self.waypoints_total,
            "offset_m": None if self.offset is None else {k: round(v, 5) for k, v in self.offset.as_dict().items()},
            "thrust_n": {"min": round(self.thrust_min_n, 4), "max": round(self.thrust_max_n, 4)},
            "wall_s": round(self.wall_s, 3),
            "realtime_factor": round(self.realtime_factor, 2),
        }
        if self.negative_thrust_fraction is not None:
            out["negative_thrust_fraction"] = round(self.negative_thrust_fraction, 4)
        if self.segments is not None:
            out["segments"] = [m.as_dict() for m in self.segments]
        return out


def _route_length(route: Route) -> float:
    return sum(route.leg(i)[2] for i in range(1, len(route.vertices)))


@dataclass(frozen=True)
class _PlantHooks:
    """What the shared loop needs to know about one airframe's plant.

    step(t, x, thrusts, n) -> x after n physics steps with the thrusts held; state(t, x) -> VehicleState;
    record(trace, x, state, info) appends the airframe's own sample fields (Euler angles
    and extras); moved(x) is True once the vehicle has left its start; diverged(t, x) is
    None or the reason, in words, the run blew up.
    """

    step: Callable[[float, list[float], Sequence[float], int], list[float]]
    state: Callable[[float, list[float]], VehicleState]
    record: Callable[[Trace, list[float], VehicleState, Any], None]
    moved: Callable[[list[float]], bool]
    diverged: Callable[[float, list[float]], str | None]


@dataclass
class _LoopOutcome:
    status: RunStatus
    reason: str
    trace: Trace
    thrust_lo: float
    thrust_hi: float
    last_index: int
    first_motion_t: float | None
    done_t: float | None
    t: float
    wall_s: float


def _fly(
    controller,
    hooks: _PlantHooks,
    x: list[float],
    route: Route,
    config: RunConfig,
    max_time: float,
    stuck_after_s: float,
    done_reason: str,
    progress: Callable[[float, int, int], None] | None,
    noise: CommandNoise | None,
    total: int,
) -> _LoopOutcome:
    """The closed loop both airframes share: control, record, check, integrate, repeat."""
    dt = 1.0 / config.physics_rate_hz
    ratio = config.physics_rate_hz // config.control_rate_hz
    t = 0.0
    state = hooks.state(t, x)
    memory = controller.initial_memory(state)
    trace = Trace()
    thrust_lo, thrust_hi = math.inf, -math.inf
    status, reason = RunStatus.TIMEOUT, f"the mission did not end within {max_time:.0f} s of sim time"
    last_progress_t = 0.0
    last_index, last_index_change_t = -1, 0.0
    first_motion_t: float | None = None
    done_t: float | None = None
    wall0 = time.perf_counter()
    steps = 0
    while t < max_time:
        state = hooks.state(t, x)
        disturbance = noise.sample() if noise is not None else None
        thrusts, memory, info = controller.step(state, memory, disturbance)
        lo, hi = min(thrusts), max(thrusts)
        thrust_lo, thrust_hi = min(thrust_lo, lo), max(thrust_hi, hi)
        trace.time_s.append(t)
        trace.position_ned_m.append(state.position_ned_m)
        hooks.record(trace, x, state, info)
        trace.thrusts_n.append(thrusts)
        trace.target_index.append(info.target_index)
        if first_motion_t is None and hooks.moved(x):
            first_motion_t = t
        if info.done:
            done_t = t
            status, reason = RunStatus.COMPLETED, done_reason
            break
        if info.target_index != last_index:
            last_index, last_index_change_t = info.target_index, t
        elif t - last_index_change_t > stuck_after_s:
            status = RunStatus.STUCK
            reason = f"no progress towards waypoint {info.target_index} for {stuck_after_s:.0f} s"
            break
        if progress is not None and t - last_progress_t >= 1.0:
            last_progress_t = t
            progress(t, _reached(route, info.target_index, info.done), total)
        x = hooks.step(t, x, thrusts, ratio)
        steps += ratio
        t = steps * dt
        why = hooks.diverged(t, x)
        if why is not None:
            status, reason = RunStatus.DIVERGED, why
            break
    wall = time.perf_counter() - wall0
    return _LoopOutcome(status, reason, trace, thrust_lo, thrust_hi, last_index, first_motion_t, done_t, t, wall)


def record_omni_extras(trace: Trace, state: VehicleState, info) -> None:
    """Append the omni-only trace fields of one control step (also used by hexlink sitl)."""
    trace.quaternion.append(state.quaternion)
    trace.goal_position_ned_m.append(info.goal_position_ned_m)
    trace.goal_quaternion.append(info.goal_quaternion)
    trace.force_body_n.append(info.force_body_n)
    trace.torque_body_nm.append(info.torque_body_nm)
    trace.allocation_scale.append(info.allocation_scale)


def _scaled_plant(model, config: RunConfig):
    """The plant's truth: the model with mass and inertia scaled (model mismatch)."""
    return replace(
        model,
        mass_kg=model.mass_kg * config.plant_mass_scale,
        inertia_x_kgm2=model.inertia_x_kgm2 * config.plant_inertia_scale,
        inertia_y_kgm2=model.inertia_y_kgm2 * config.plant_inertia_scale,
        inertia_z_kgm2=model.inertia_z_kgm2 * config.plant_inertia_scale,
    )


def _result(
    outcome: _LoopOutcome, route: Route, total: int, config: RunConfig, reached: int | None = None, **extra
) -> RunResult:
    """Reached count (unless given), flight time and offset (DESIGN.md section 7) of a
    finished loop; ``extra`` are the omni-only RunResult fields."""
    if reached is None:
        reached = total if outcome.status is RunStatus.COMPLETED else _reached(route, outcome.last_index, False)
    start_t = outcome.first_motion_t if outcome.first_motion_t is not None else 0.0
    end_t = outcome.done_t if outcome.done_t is not None else outcome.t
    offset = _offset_summary(outcome.trace, route, start_t, end_t, config.sample_rate_hz)
    return RunResult(
        outcome.status, outcome.reason, end_t - start_t, reached, total, offset,
        outcome.thrust_lo, outcome.thrust_hi, outcome.wall_s, outcome.t, route, outcome.trace, **extra,
    )


# --- planar hex (seed 000) ---------------------------------------------------------------


def fly_planar(
    waypoints: Sequence[Waypoint],
    controller_name: str = "path",
    model: PlanarHexParams | None = None,
    config: RunConfig = RunConfig(),
    progress: Callable[[float, int, int], None] | None = None,
    controller_factory: Callable[[Route], PlanarController] | None = None,
) -> RunResult:
    """Fly ``waypoints`` with the planar plant and a planar controller, from landed at home.

    ``progress(sim_time_s, reached, total)`` is called about once per simulated second.
    """
    model = model or PlanarHexParams()
    plant = planar_hex.PlanarPlantConfig(_scaled_plant(model, config), config.wind, config.velocity_product_terms)
    route = build_route((0.0, 0.0, 0.0), waypoints)
    controller = (
        controller_factory(route)
        if controller_factory
        else PlanarController(controller_name, model, route, 1.0 / config.control_rate_hz)
    )
    noise = CommandNoise.from_seed(config.noise_seed) if config.noise_seed is not None else None
    dt = 1.0 / config.physics_rate_hz
    max_time = config.max_time_s or 60.0 + 4.0 * _route_length(route) / 1.0
    cos_max_tilt = math.cos(config.max_tilt_rad)

    def record(trace: Trace, x, state, info) -> None:
        trace.euler_rad.append((x[10], x[8], x[6]))  # roll, pitch, yaw of the planar state

    def diverged(t: float, x) -> str | None:
        if not all(map(math.isfinite, x)) or math.cos(x[8]) * math.cos(x[10]) < cos_max_tilt:
            return f"tilt passed {math.degrees(config.max_tilt_rad):.0f} deg at t = {t:.2f} s"
        return None

    hooks = _PlantHooks(
        step=lambda t, x, u, n: planar_hex.step_held(t, x, u, plant, dt, n),
        state=planar_hex.to_vehicle_state,
        record=record,
        moved=lambda x: (abs(x[1]) + abs(x[3]) + abs(x[5])) > 1e-3,
        diverged=diverged,
    )
    outcome = _fly(controller, hooks, planar_hex.initial_state(), route, config, max_time,
                   config.stuck_after_s, "every waypoint was reached", progress, noise, len(waypoints))
    return _result(outcome, route, len(waypoints), config)


# --- omni hex (seed 001) -----------------------------------------------------------------


# A thrust counts as negative (a reversed rotor) below -1 uN: far under anything physical,
# far above the round-off (~1e-11 N) that eq. 9 leaves on rotors that should be at zero.
NEGATIVE_THRUST_TOLERANCE_N = 1e-6


def negative_thrust_fraction(thrusts_n: Sequence[Sequence[float]],
                             tolerance_n: float = NEGATIVE_THRUST_TOLERANCE_N) -> float:
    """Share of samples in which at least one rotor thrust is below zero (a reversed rotor),
    i.e. below ``-tolerance_n``."""
    if len(thrusts_n) == 0:
        return 0.0
    return float(np.mean((np.asarray(thrusts_n) < -tolerance_n).any(axis=1)))


def trace_segments(trace: Trace) -> list[SegmentMetrics]:
    """:func:`sim.segments.segment_metrics` of an omni-hex trace."""
    return segment_metrics(trace.time_s, trace.position_ned_m, trace.quaternion,
                           trace.goal_position_ned_m, trace.goal_quaternion, trace.target_index)


def fly_omni(
    waypoints: Sequence[Waypoint],
    controller_name: str = "lyapunov",
    model: OmniHexParams | None = None,
    config: RunConfig = RunConfig(),
    progress: Callable[[float, int, int], None] | None = None,
    timed_s: float | None = None,
    controller_factory: Callable[[Sequence[Waypoint]], OmniController] | None = None,
) -> RunResult:
    """Fly ``waypoints`` (poses) with the omni-hex plant and a seed 001 controller, from
    landed at home (the paper's "all the vehicle's states are null").

    ``timed_s`` None: each item is held until reached (position inside its acceptance
    radius, attitude within 2 deg) and its hold has passed. ``timed_s`` = T: the paper's
    schedule, item k commanded at k T and the run ends at n T. Omni results carry per-item
    ``segments`` (:mod:`sim.segments`) and the ``negative_thrust_fraction``; in timed mode
    an item counts as reached if its segment ended inside the arrival tolerances.
    ``controller_factory(waypoints)`` replaces the default controller (gains, smoother).
    """
    model = model or OmniHexParams()
    plant = _scaled_plant(model, config)
    controller = (
        controller_factory(waypoints)
        if controller_factory
        else OmniController.from_waypoints(controller_name, model, waypoints,
                                           control_period_s=1.0 / config.control_rate_hz, timed_s=timed_s)
    )
    timed_s = controller.timed_s
    route = controller.route
    total = len(waypoints)
    dt = 1.0 / config.physics_rate_hz
    if timed_s is not None:
        max_time = config.max_time_s or total * timed_s + 1.0
        stuck_after = math.inf  # the schedule moves on by itself
        done_reason = f"every item was commanded for its {timed_s:g} s slot"
    else:
        max_time = config.max_time_s or 60.0 + 4.0 * _route_length(route) + sum(route.hold_s)
        stuck_after = config.stuck_after_s + max(route.hold_s)
        done_reason = "every waypoint was reached"
    start = omni_hex.initial_state()
    max_speed2 = config.max_speed_mps ** 2
    max_rate2 = config.max_body_rate_radps ** 2

    def record(trace: Trace, x, state, info) -> None:
        trace.euler_rad.append(quat_to_euler(state.quaternion))
        record_omni_extras(trace, state, info)

    def moved(x) -> bool:
        turned = abs(x[6] - start[6]) + abs(x[7] - start[7]) + abs(x[8] - start[8]) + abs(x[9] - start[9])
        return abs(x[0] - start[0]) + abs(x[1] - start[1]) + abs(x[2] - start[2]) + turned > 1e-3

    def diverged(t: float, x) -> str | None:
        if not all(map(math.isfinite, x)):
            return f"the state stopped being finite at t = {t:.2f} s"
        if x[3] * x[3] + x[4] * x[4] + x[5] * x[5] > max_speed2:
            return f"the speed passed {config.max_speed_mps:g} m/s at t = {t:.2f} s"
        if x[10] * x[10] + x[11] * x[11] + x[12] * x[12] > max_rate2:
            return f"the body rate passed {config.max_body_rate_radps:g} rad/s at t = {t:.2f} s"
        return None

    def step_held(t: float, x: list[float], u: Sequence[float], n: int) -> list[float]:
        u = omni_hex.clamp_thrusts(u, plant)  # the rotors give no more than the plant's limits
        for k in range(n):
            x = omni_hex.step(t + k * dt, x, u, plant, dt)
        return x

    hooks = _PlantHooks(
        step=step_held,
        state=omni_hex.to_vehicle_state,
        record=record,
        moved=moved,
        diverged=diverged,
    )
    outcome = _fly(controller, hooks, start, route, config, max_time, stuck_after, done_reason,
                   progress, None, total)
    segments = tuple(trace_segments(outcome.trace)) if outcome.trace.time_s else ()
    extra: dict = {
        "airframe": "omni-hex",
        "segments": segments,
        "negative_thrust_fraction": negative_thrust_fraction(outcome.trace.thrusts_n),
    }
    if timed_s is not None and outcome.status is RunStatus.COMPLETED:
        tolerance_deg = math.degrees(getattr(controller, "attitude_tolerance_rad", DEFAULT_ATTITUDE_TOLERANCE_RAD))
        vertices = [outcome.trace.target_index[a] for a, _ in segment_bounds(outcome.trace.target_index)]
        extra["reached"] = sum(
            1 for vertex, m in zip(vertices, segments)
            if m.final_position_error_m <= route.radius_m[vertex] and m.final_attitude_error_deg <= tolerance_deg
        )
    return _result(outcome, route, total, config, **extra)


def _reached(route: Route, target_index: int, done: bool) -> int:
    """Waypoints reached (vertex 0 is the start, not a waypoint)."""
    return route.last if done else max(0, target_index - 1)


def _offset_summary(trace: Trace, route: Route, start_t: float, end_t: float, rate_hz: float) -> OffsetSummary | None:
    """Offset samples at a fixed rate between first motion and arrival (DESIGN.md section 7)."""
    times = np.asarray(trace.time_s)
    if len(times) < 2 or end_t <= start_t:
        return None
    positions = np.asarray(trace.position_ned_m)
    sample_t = np.arange(start_t, end_t + 1e-9, 1.0 / rate_hz)
    sampled = np.column_stack([np.interp(sample_t, times, positions[:, k]) for k in range(3)])
    return summarize_offsets(polyline_distance(sampled, np.asarray(route.vertices)))


def euler_of(state) -> tuple[float, float, float]:  # pragma: no cover - convenience for notebooks
    return quat_to_euler(state.quaternion)
