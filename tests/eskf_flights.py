"""Synthetic flights for the navigation filter's tests (tests/test_eskf.py).

A flight is an analytic trajectory (position and yaw as functions of time), a multirotor's
attitude derived from it (body z against the specific force, nose at the yaw), and from
those the exact specific force and body rates (central differences of the analytic
functions, accurate to about 1e-8), plus seeded sensor errors of known densities: IMU white
noise, turn-on biases and bias random walks; magnetometer, barometer (offset, drift) and
GPS (white noise, latency) as the sensor models of issue 13 will make them.

Each IMU sample stamped t_k carries the rates and specific force at the middle of
(t_k - dt, t_k], as an IMU's integrated samples do; truth is taken at t_k.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from hexlink.estimation import Eskf, EskfSettings
from hexlink.geometry import ned_to_geodetic, quat_to_euler, wrap_pi
from hexlink.measurements import FIX_3D, BaroSample, GpsFix, ImuSample, MagSample

ORIGIN = (47.397742, 8.545594, 488.0)
DT = 1.0 / 250.0
GRAVITY = 9.81
ALIGN_S = 3.0
DECLINATION = math.radians(3.0)
INCLINATION = math.radians(63.5)
STRENGTH = 0.48
FIELD_NED = np.array([STRENGTH * math.cos(INCLINATION) * math.cos(DECLINATION),
                      STRENGTH * math.cos(INCLINATION) * math.sin(DECLINATION),
                      STRENGTH * math.sin(INCLINATION)])


@dataclass(frozen=True)
class SensorErrors:
    """The sensors' true errors (what the filter does not know)."""

    gyro_density: float = 3.0e-4  # rad/s/sqrt(Hz) (BMI088 0.014 deg/s/sqrt(Hz) = 2.4e-4)
    accel_density: float = 2.0e-3  # m/s^2/sqrt(Hz) (BMI088 160 ug/sqrt(Hz) = 1.6e-3)
    gyro_bias: tuple[float, float, float] = (0.01, -0.008, 0.006)  # rad/s, turn-on
    accel_bias: tuple[float, float, float] = (0.08, -0.06, 0.05)  # m/s^2, turn-on
    gyro_bias_walk: float = 2.0e-5  # rad/s/sqrt(s)
    accel_bias_walk: float = 1.0e-4  # m/s^2/sqrt(s)
    mag_noise: float = 0.003  # gauss
    baro_noise: float = 0.3  # m
    baro_offset: float = 2.0  # m
    baro_drift: float = 0.01  # m/sqrt(s)
    gps_h_noise: float = 0.35  # m
    gps_v_noise: float = 0.6  # m
    gps_vel_noise: float = 0.05  # m/s
    gps_latency: float = 0.15  # s
    gps_eph: float = 0.8
    gps_epv: float = 1.2


def _smooth(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)


def mission_path(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Still until ALIGN_S, a climb to 10 m (3-8 s), a full yaw turn in the hover (8-16 s),
    then a 15 m circle at 5 m/s (speed ramped up over 5 s), nose along the track."""
    radius, omega, ramp = 15.0, 5.0 / 15.0, 5.0
    tau = np.maximum(t - 16.0, 0.0)
    theta = np.where(tau < ramp, omega * (tau / 2 - ramp / (2 * math.pi) * np.sin(math.pi * tau / ramp)),
                     omega * (ramp / 2 + tau - ramp))
    height = 10.0 * _smooth((t - ALIGN_S) / 5.0)
    pos = np.stack([radius * np.sin(theta), radius * (1.0 - np.cos(theta)), -height], axis=-1)
    yaw = 0.4 + 2.0 * math.pi * _smooth((t - 8.0) / 8.0) + theta
    return pos, yaw


def hover_path(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Still until ALIGN_S, a climb to 5 m over 4 s, then a hover with a slow 0.5 m sway."""
    climb = _smooth((t - ALIGN_S) / 4.0)
    sway = 0.5 * np.sin(2 * math.pi * 0.1 * np.maximum(t - 7.0, 0.0))
    pos = np.stack([sway, 0.3 * sway, -5.0 * climb], axis=-1)
    return pos, np.full_like(t, -2.0)


def slalom_path(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Still until ALIGN_S, a climb to 10 m (3-7 s), then north at up to 6 m/s weaving 2.5 m
    east and west every 3 s (up to 11 m/s^2 across: a vehicle flown at full tilt, as the
    ``stabilize`` baseline flies), nose north."""
    on = _smooth((t - 7.0) / 3.0)
    tau = np.maximum(t - 7.0, 0.0)
    omega = 2.0 * math.pi / 3.0
    pos = np.stack([6.0 * (tau - 1.5 * _smooth(tau / 3.0)) * on, 2.5 * np.sin(omega * tau) * on,
                    -10.0 * _smooth((t - ALIGN_S) / 4.0)], axis=-1)
    return pos, np.full_like(t, 0.3)


PATHS: dict[str, Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]] = {
    "mission": mission_path, "hover": hover_path, "slalom": slalom_path}


def _attitude(acc: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(n, 3, 3) body-to-NED matrices: body z opposite the specific force, nose at yaw."""
    force = acc - np.array([0.0, 0.0, GRAVITY])
    z = -force / np.linalg.norm(force, axis=-1, keepdims=True)
    heading = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=-1)
    y = np.cross(z, heading)
    y /= np.linalg.norm(y, axis=-1, keepdims=True)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=-1)


def kinematics(path: Callable, t: np.ndarray):
    """Position, velocity, acceleration (NED) and attitude at times t, differentiated
    numerically from the analytic path."""
    h = 1.0e-3
    p0, yaw0 = path(t)
    pp, _ = path(t + h)
    pm, _ = path(t - h)
    vel = (pp - pm) / (2 * h)
    acc = (pp - 2 * p0 + pm) / (h * h)
    return p0, vel, acc, _attitude(acc, yaw0)


def rates_and_force(path: Callable, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body rates (vee of R^T dR/dt), specific force in the body frame, attitude, at t."""
    h = 1.0e-4
    _, _, acc, r = kinematics(path, t)
    _, _, _, rp = kinematics(path, t + h)
    _, _, _, rm = kinematics(path, t - h)
    rdot = (rp - rm) / (2 * h)
    omega = np.einsum("nji,njk->nik", r, rdot)
    rates = np.stack([omega[:, 2, 1], omega[:, 0, 2], omega[:, 1, 0]], axis=-1)
    force = np.einsum("nji,nj->ni", r, acc - np.array([0.0, 0.0, GRAVITY]))
    return rates, force, r


def _quaternion(r: np.ndarray) -> tuple[float, float, float, float]:
    w = math.sqrt(max(0.0, 1.0 + r[0, 0] + r[1, 1] + r[2, 2])) / 2.0
    x = math.copysign(math.sqrt(max(0.0, 1.0 + r[0, 0] - r[1, 1] - r[2, 2])) / 2.0, r[2, 1] - r[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1.0 - r[0, 0] + r[1, 1] - r[2, 2])) / 2.0, r[0, 2] - r[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1.0 - r[0, 0] - r[1, 1] + r[2, 2])) / 2.0, r[1, 0] - r[0, 1])
    return (w, x, y, z)


@dataclass
class Flight:
    """Samples step by step, and the truth at each step's time."""

    imu: list[ImuSample]
    mag: list[MagSample | None]
    baro: list[BaroSample | None]
    fixes: list[list[GpsFix]]  # delivered at this step (valid earlier)
    true_pos: np.ndarray
    true_vel: np.ndarray
    true_euler: np.ndarray
    gyro_bias: np.ndarray
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))


@lru_cache(maxsize=16)
def make_flight(name: str, duration_s: float, seed: int = 1, errors: SensorErrors = SensorErrors()) -> Flight:
    """The samples of flight ``name`` over ``duration_s`` seconds, seeded."""
    rng = np.random.default_rng(seed)
    path = PATHS[name]
    n = round(duration_s / DT)
    times = np.arange(1, n + 1) * DT
    rates, force, _ = rates_and_force(path, times - 0.5 * DT)
    pos, vel, _, r_true = kinematics(path, times)
    walk = math.sqrt(DT)
    gyro_bias = np.array(errors.gyro_bias) + np.cumsum(rng.normal(0.0, errors.gyro_bias_walk * walk, (n, 3)), axis=0)
    accel_bias = np.array(errors.accel_bias) + np.cumsum(rng.normal(0.0, errors.accel_bias_walk * walk, (n, 3)),
                                                         axis=0)
    gyro = rates + gyro_bias + rng.normal(0.0, errors.gyro_density / math.sqrt(DT), (n, 3))
    accel = force + accel_bias + rng.normal(0.0, errors.accel_density / math.sqrt(DT), (n, 3))
    field_body = np.einsum("nji,j->ni", r_true, FIELD_NED) + rng.normal(0.0, errors.mag_noise, (n, 3))
    baro_drift = np.cumsum(rng.normal(0.0, errors.baro_drift * walk, n))
    baro_alt = ORIGIN[2] - pos[:, 2] + errors.baro_offset + baro_drift + rng.normal(0.0, errors.baro_noise, n)
    gps_noise = rng.normal(0.0, 1.0, (n, 3)) * np.array([errors.gps_h_noise, errors.gps_h_noise, errors.gps_v_noise])
    vel_noise = rng.normal(0.0, errors.gps_vel_noise, (n, 3))
    imu, mags, baros = [], [], []
    fixes: list[list[GpsFix]] = [[] for _ in range(n)]
    delay_steps = round(errors.gps_latency / DT)
    for k in range(n):
        t = float(times[k])
        imu.append(ImuSample(t, (float(accel[k, 0]), float(accel[k, 1]), float(accel[k, 2])),
                             (float(gyro[k, 0]), float(gyro[k, 1]), float(gyro[k, 2]))))
        on = (k + 1) % 5 == 0
        mags.append(MagSample(t, (float(field_body[k, 0]), float(field_body[k, 1]), float(field_body[k, 2])))
                    if on else None)
        baros.append(BaroSample(t, float(baro_alt[k]), 1013.25) if on else None)
        if (k + 1) % 25 == 0 and k + delay_steps < n:
            noisy = pos[k] + gps_noise[k]
            lat, lon, alt = ned_to_geodetic(float(noisy[0]), float(noisy[1]), float(noisy[2]), ORIGIN)
            v = vel[k] + vel_noise[k]
            fixes[k + delay_steps].append(GpsFix(t, lat, lon, alt, (float(v[0]), float(v[1]), float(v[2])),
                                                 errors.gps_eph, errors.gps_epv, FIX_3D, 12))
    euler = np.array([quat_to_euler(_quaternion(r)) for r in r_true])
    return Flight(imu, mags, baros, fixes, pos, vel, euler, gyro_bias, times)


def shifted(fix: GpsFix, north_m: float) -> GpsFix:
    """The fix moved ``north_m`` north (an outlier or a jump)."""
    return fix._replace(latitude_deg=fix.latitude_deg + north_m / 111_200.0)


@dataclass
class Run:
    """What the filter estimated along a flight, step by step."""

    eskf: Eskf
    memories: list
    pos: np.ndarray
    vel: np.ndarray
    euler: np.ndarray
    gyro_bias: np.ndarray
    statuses: list


def fly(flight: Flight, settings: EskfSettings | None = None,
        fix_filter: Callable[[GpsFix], GpsFix | None] | None = None, keep_every: int = 25) -> Run:
    """Run the filter over the flight; ``fix_filter`` may drop (None) or alter a fix."""
    eskf = Eskf(ORIGIN, settings or EskfSettings())
    memory = eskf.initial_memory()
    n = len(flight.imu)
    pos, vel, euler, bias = (np.zeros((n, 3)) for _ in range(4))
    memories, statuses = [], []
    for k in range(n):
        memory = eskf.predict(memory, flight.imu[k])
        mag, baro = flight.mag[k], flight.baro[k]
        if mag is not None:
            memory = eskf.fuse_mag(memory, mag)
        if baro is not None:
            memory = eskf.fuse_baro(memory, baro)
        for fix in flight.fixes[k]:
            used = fix_filter(fix) if fix_filter is not None else fix
            if used is not None:
                memory = eskf.fuse_gps(memory, used)
        nominal = memory.nominal
        pos[k], vel[k] = nominal.position_ned_m, nominal.velocity_ned_mps
        euler[k] = quat_to_euler(nominal.quaternion)
        bias[k] = nominal.gyro_bias_radps
        if k % keep_every == 0:
            memories.append(memory)
            statuses.append(eskf.status(memory))
    return Run(eskf, memories, pos, vel, euler, bias, statuses)


def rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def errors(flight: Flight, run: Run, since_s: float) -> dict[str, float]:
    """RMS errors from ``since_s`` on: roll and pitch, yaw (deg), velocity (m/s, norm),
    horizontal and vertical position (m)."""
    k = flight.times >= since_s
    d_euler = np.array([[wrap_pi(a - b) for a, b in zip(e, t)] for e, t in zip(run.euler[k], flight.true_euler[k])])
    return {
        "roll_pitch_deg": math.degrees(rms(d_euler[:, :2])),
        "yaw_deg": math.degrees(rms(d_euler[:, 2])),
        "velocity_mps": rms(np.linalg.norm(run.vel[k] - flight.true_vel[k], axis=1)),
        "horizontal_m": rms(np.linalg.norm(run.pos[k, :2] - flight.true_pos[k, :2], axis=1)),
        "vertical_m": rms(run.pos[k, 2] - flight.true_pos[k, 2]),
    }


def trace() -> dict[str, np.ndarray]:
    """A short flight's estimate, to compare two builds of the filter bit for bit."""
    flight = make_flight("mission", 24.0, seed=3)
    run = fly(flight, keep_every=50)
    covariances = np.array([m.covariance for m in run.memories])
    return {"pos": run.pos, "vel": run.vel, "euler": run.euler, "covariance": covariances}


def main(out: str) -> None:
    """Write :func:`trace` to ``out`` (.npz): tests/test_eskf.py runs this in a second
    interpreter on the checkout's source."""
    np.savez(out, **trace())


if __name__ == "__main__":
    import sys

    main(sys.argv[1])
