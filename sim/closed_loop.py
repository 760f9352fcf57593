"""In-process runner: a plant and a hexlink controller in one loop, no sockets.

The one place where ``sim`` uses hexlink's controllers (DESIGN.md section 2). Physics runs
RK4 at ``physics_rate_hz``; the controller runs every ``physics_rate_hz / control_rate_hz``
physics steps on the state at that instant and its thrusts are held in between, exactly as
the lockstep SITL pair does over UDP.

A run ends with a :class:`RunStatus` and the reason in words, as rotorpy's runs do.
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np

from hexlink.airframe import PlanarHexParams
from hexlink.control.planar import PlanarController
from hexlink.control.route import Route, build_route
from hexlink.geometry import quat_to_euler
from hexlink.metrics import OffsetSummary, polyline_distance, summarize_offsets
from hexlink.mission.items import Waypoint
from sim import planar_hex
from sim.noise import CommandNoise
from sim.wind import CALM, Wind

__all__ = ["RunStatus", "RunConfig", "RunResult", "Trace", "fly_planar"]


class RunStatus(enum.Enum):
    COMPLETED = "completed"
    DIVERGED = "diverged"
    STUCK = "stuck"
    TIMEOUT = "timeout"


@dataclass(frozen=True)
class RunConfig:
    """How a run is set up: rates, limits, disturbances."""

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


@dataclass
class Trace:
    """What a run recorded at the control rate, for plots and tests (NED, SI)."""

    time_s: list[float] = field(default_factory=list)
    position_ned_m: list[tuple[float, float, float]] = field(default_factory=list)
    euler_rad: list[tuple[float, float, float]] = field(default_factory=list)
    thrusts_n: list[list[float]] = field(default_factory=list)
    target_index: list[int] = field(default_factory=list)


@dataclass(frozen=True)
class RunResult:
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

    @property
    def realtime_factor(self) -> float:
        return self.sim_time_s / self.wall_s if self.wall_s > 0 else math.inf

    def summary_dict(self) -> dict:
        """The object ``hexsim run --json`` prints (issue: flight core, item 7)."""
        return {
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


def _route_length(route: Route) -> float:
    return sum(route.leg(i)[2] for i in range(1, len(route.vertices)))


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
    plant_params = replace(
        model,
        mass_kg=model.mass_kg * config.plant_mass_scale,
        inertia_x_kgm2=model.inertia_x_kgm2 * config.plant_inertia_scale,
        inertia_y_kgm2=model.inertia_y_kgm2 * config.plant_inertia_scale,
        inertia_z_kgm2=model.inertia_z_kgm2 * config.plant_inertia_scale,
    )
    plant = planar_hex.PlanarPlantConfig(plant_params, config.wind, config.velocity_product_terms)
    route = build_route((0.0, 0.0, 0.0), waypoints)
    controller = (
        controller_factory(route)
        if controller_factory
        else PlanarController(controller_name, model, route, 1.0 / config.control_rate_hz)
    )
    noise = CommandNoise.from_seed(config.noise_seed) if config.noise_seed is not None else None
    dt = 1.0 / config.physics_rate_hz
    ratio = config.physics_rate_hz // config.control_rate_hz
    max_time = config.max_time_s or 60.0 + 4.0 * _route_length(route) / 1.0
    total = len(waypoints)

    x = planar_hex.initial_state()
    t = 0.0
    state = planar_hex.to_vehicle_state(t, x)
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
        state = planar_hex.to_vehicle_state(t, x)
        disturbance = noise.sample() if noise is not None else None
        thrusts, memory, info = controller.step(state, memory, disturbance)
        lo, hi = min(thrusts), max(thrusts)
        thrust_lo, thrust_hi = min(thrust_lo, lo), max(thrust_hi, hi)
        roll, pitch, yaw = x[10], x[8], x[6]
        trace.time_s.append(t)
        trace.position_ned_m.append(state.position_ned_m)
        trace.euler_rad.append((roll, pitch, yaw))
        trace.thrusts_n.append(thrusts)
        trace.target_index.append(info.target_index)
        if first_motion_t is None and (abs(x[1]) + abs(x[3]) + abs(x[5])) > 1e-3:
            first_motion_t = t
        if info.done:
            done_t = t
            status, reason = RunStatus.COMPLETED, "every waypoint was reached"
            break
        if info.target_index != last_index:
            last_index, last_index_change_t = info.target_index, t
        elif t - last_index_change_t > config.stuck_after_s:
            status = RunStatus.STUCK
            reason = f"no progress towards waypoint {info.target_index} for {config.stuck_after_s:.0f} s"
            break
        if progress is not None and t - last_progress_t >= 1.0:
            last_progress_t = t
            progress(t, _reached(route, info.target_index, info.done), total)
        for _ in range(ratio):
            x = planar_hex.step(t, x, thrusts, plant, dt)
            steps += 1
            t = steps * dt
        if not all(map(math.isfinite, x)) or math.cos(x[8]) * math.cos(x[10]) < math.cos(config.max_tilt_rad):
            status = RunStatus.DIVERGED
            reason = f"tilt passed {math.degrees(config.max_tilt_rad):.0f} deg at t = {t:.2f} s"
            break
    wall = time.perf_counter() - wall0
    reached = total if status is RunStatus.COMPLETED else _reached(route, last_index, False)
    start_t = first_motion_t if first_motion_t is not None else 0.0
    end_t = done_t if done_t is not None else t
    offset = _offset_summary(trace, route, start_t, end_t, config.sample_rate_hz)
    return RunResult(
        status, reason, end_t - start_t, reached, total, offset, thrust_lo, thrust_hi, wall, t, route, trace
    )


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
