"""What one step of the navigation filter costs, for ``hexlink bench``.

:func:`filter_step_cost_us` flies the filter along a synthetic 10 m circle at 5 m/s and 10 m
up (exact specific force and rates plus seeded white noise), with the update mix of a
typical sensor set: IMU 250 Hz, magnetometer 50 Hz, barometer 50 Hz, GPS 10 Hz delivered
0.12 s late, and returns the mean wall time of one 250 Hz step (predict and whatever
updates fall in it) in microseconds. The clock is read here and only here: the filter
itself never sees it.
"""

from __future__ import annotations

import math
import random
import time

from hexlink.control import build_kind
from hexlink.estimation.filter import Eskf
from hexlink.geometry import euler_to_quat, ned_to_geodetic, quat_to_dcm
from hexlink.measurements import FIX_3D, BaroSample, GpsFix, ImuSample, MagSample

__all__ = ["BENCH_ORIGIN", "COMPILED_MODULES", "filter_benchmarks", "filter_step_cost_us", "synthetic_samples"]

# The filter's modules that setup.py compiles (its settings and this module stay source).
COMPILED_MODULES = [f"hexlink.estimation.{name}" for name in
                    ("nominal", "covariance", "memory", "propagation", "delay", "fusion", "health", "filter")]

BENCH_ORIGIN = (47.397742, 8.545594, 488.0)
_RADIUS_M = 10.0
_SPEED_MPS = 5.0
_HEIGHT_M = 10.0
_GPS_DELAY_S = 0.12


def synthetic_samples(steps: int, seed: int = 0, period_s: float = 1.0 / 250.0) -> list[tuple]:
    """``steps`` rows of (imu, mag or None, baro or None, fix or None): 2 s still on the
    ground (alignment), then the circle flown at constant speed with the nose along the
    track (constant yaw rate, level: the specific force is the centripetal acceleration
    less gravity, in the body frame)."""
    rng = random.Random(seed)
    omega = _SPEED_MPS / _RADIUS_M
    decl, incl, strength = math.radians(3.0), math.radians(63.5), 0.48
    field_ned = (strength * math.cos(incl) * math.cos(decl), strength * math.cos(incl) * math.sin(decl),
                 strength * math.sin(incl))
    rows: list[tuple] = []
    gps_queue: list[GpsFix] = []
    for k in range(1, steps + 1):
        t = k * period_s
        flying = t > 2.0
        tau = t - 2.0 if flying else 0.0
        angle = omega * tau
        if flying:
            pos = (_RADIUS_M * math.cos(angle) - _RADIUS_M, _RADIUS_M * math.sin(angle), -_HEIGHT_M)
            vel = (-_SPEED_MPS * math.sin(angle), _SPEED_MPS * math.cos(angle), 0.0)
            acc = (-_SPEED_MPS * omega * math.cos(angle), -_SPEED_MPS * omega * math.sin(angle), 0.0)
            yaw, rate = angle + 0.5 * math.pi, omega
        else:
            pos, vel, acc, yaw, rate = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.5 * math.pi, 0.0
        r = quat_to_dcm(euler_to_quat(0.0, 0.0, yaw))
        force = (acc[0], acc[1], acc[2] - 9.81)
        body = tuple(r[0][i] * force[0] + r[1][i] * force[1] + r[2][i] * force[2] for i in range(3))
        imu = ImuSample(t, (body[0] + rng.gauss(0.0, 0.02), body[1] + rng.gauss(0.0, 0.02),
                            body[2] + rng.gauss(0.0, 0.02)),
                        (rng.gauss(0.0, 0.002), rng.gauss(0.0, 0.002), rate + rng.gauss(0.0, 0.002)))
        mag = baro = fix = None
        if k % 5 == 0:
            m = tuple(r[0][i] * field_ned[0] + r[1][i] * field_ned[1] + r[2][i] * field_ned[2] for i in range(3))
            mag = MagSample(t, (m[0] + rng.gauss(0.0, 0.005), m[1] + rng.gauss(0.0, 0.005),
                                m[2] + rng.gauss(0.0, 0.005)))
            baro = BaroSample(t, BENCH_ORIGIN[2] - pos[2] + rng.gauss(0.0, 0.5), 1000.0)
        if k % 25 == 0:
            lat, lon, alt = ned_to_geodetic(pos[0] + rng.gauss(0.0, 0.3), pos[1] + rng.gauss(0.0, 0.3),
                                            pos[2] + rng.gauss(0.0, 0.5), BENCH_ORIGIN)
            gps_queue.append(GpsFix(t, lat, lon, alt, (vel[0] + rng.gauss(0.0, 0.1), vel[1] + rng.gauss(0.0, 0.1),
                                                       vel[2] + rng.gauss(0.0, 0.1)), 0.8, 1.2, FIX_3D, 12))
        if gps_queue and gps_queue[0].time_s <= t - _GPS_DELAY_S + 1e-9:
            fix = gps_queue.pop(0)
        rows.append((imu, mag, baro, fix))
    return rows


def filter_step_cost_us(steps: int = 5000, seed: int = 0, eskf: Eskf | None = None) -> float:
    """Mean cost of one 250 Hz filter step (predict plus the updates due in it), in
    microseconds, over ``steps`` steps after alignment (the synthetic data are built
    before the clock starts)."""
    eskf = eskf if eskf is not None else Eskf(BENCH_ORIGIN)
    rows = synthetic_samples(steps + 600, seed)
    memory = eskf.initial_memory()
    clock = time.perf_counter_ns
    start = 0
    for index, (imu, mag, baro, fix) in enumerate(rows):
        if index == 600:
            start = clock()
        memory = eskf.predict(memory, imu)
        if mag is not None:
            memory = eskf.fuse_mag(memory, mag)
        if baro is not None:
            memory = eskf.fuse_baro(memory, baro)
        if fix is not None:
            memory = eskf.fuse_gps(memory, fix)
        eskf.to_vehicle_state(memory, imu)
    return (clock() - start) / 1000.0 / steps


def filter_benchmarks(quick: bool = False) -> dict:
    """``hexlink bench`` figures: the filter step's cost (us, best of three runs, so that a
    busy machine's outliers count less) and which build was measured."""
    steps = 2000 if quick else 10000
    return {"filter_build": build_kind(COMPILED_MODULES),
            "filter_step_us": round(min(filter_step_cost_us(steps, seed) for seed in range(3)), 2)}
