"""The plant's sensor models (sim.sensors.SensorSuite) and the true specific force they read
(sim.plant_model.PlantModel.specific_force_body).

Statistics are measured on long seeded runs against the spec's numbers, with tolerances of
several standard errors of each estimate (given with each test); a wrong model (a density
read as a sigma, a time constant off by two, a latency off by a step) misses them by far.
"""

from __future__ import annotations

import dataclasses
import math
import statistics

import pytest

from hexlink.airframe import load_airframe
from hexlink.atmosphere import pressure_altitude_m, pressure_hpa
from hexlink.geometry import LocalGeodetic, euler_to_quat, ned_to_geodetic, quat_rotate
from hexlink.sensor_spec import SensorSpec, SensorSpecError, load_sensor_spec
from hexlink.state import VehicleState
from sim import omni_hex, planar_hex
from sim.imu_interval import interval_means
from sim.plant_model import PlantModel
from sim.sensors import DEFAULT_HOME, SensorSuite
from sim.wind import Wind

RATE = 250
DEFAULT = load_sensor_spec("default")
IDEAL = load_sensor_spec("ideal")
G = 9.81


def still(t_s: float, q=(1.0, 0.0, 0.0, 0.0), position=(3.0, -4.0, -10.0), velocity=(0.0, 0.0, 0.0),
          rates=(0.0, 0.0, 0.0)) -> VehicleState:
    return VehicleState(t_s, position, velocity, q, rates)


def fly(suite: SensorSuite, steps: int, rate: int = RATE, state=still, force=(0.0, 0.0, -G)):
    """Each step's (state, readings, accel bias and gyro bias before the step)."""
    out = []
    for k in range(steps):
        s = state(k / rate)
        biases = (tuple(suite.accel_bias_mps2), tuple(suite.gyro_bias_radps))
        out.append((s, suite.step(s, force), biases))
    return out


def within(measured: float, expected: float, relative: float) -> bool:
    return abs(measured - expected) <= relative * expected


# --- the IMU --------------------------------------------------------------------------------


def test_imu_white_noise_is_the_density_over_root_dt():
    """60 s at 250 Hz: 15000 samples per axis, std known to 0.6 % (1 / sqrt(2N)); 3 % allowed."""
    imu = DEFAULT.imu
    suite = SensorSuite(DEFAULT, seed=3)
    run = fly(suite, 60 * RATE)
    for axis in range(3):
        truth = (0.0, 0.0, -G)[axis]
        accel = [r.imu.accel_mps2[axis] - truth - b[0][axis] for _, r, b in run]
        gyro = [r.imu.gyro_radps[axis] - b[1][axis] for _, r, b in run]
        assert within(statistics.pstdev(accel), imu.accel_noise_mps2_per_rt_hz * math.sqrt(RATE), 0.03)
        assert within(statistics.pstdev(gyro), imu.gyro_noise_radps_per_rt_hz * math.sqrt(RATE), 0.03)
        assert abs(statistics.fmean(gyro)) < 4 * imu.gyro_noise_radps_per_rt_hz * math.sqrt(RATE) / math.sqrt(len(run))


def slow(spec: SensorSpec, rate: float) -> SensorSpec:
    """``spec`` with every sensor at most ``rate`` (a suite stepped at ``rate`` Hz)."""
    return dataclasses.replace(spec, mag=dataclasses.replace(spec.mag, rate_hz=min(rate, spec.mag.rate_hz)),
                               baro=dataclasses.replace(spec.baro, rate_hz=min(rate, spec.baro.rate_hz)),
                               gps=dataclasses.replace(spec.gps, rate_hz=min(rate, spec.gps.rate_hz)))


def test_imu_bias_walks_by_the_walk_times_root_time():
    """The bias after T is the turn-on bias plus a walk of variance walk^2 T: over 60 seeds
    x 3 axes (180 walks of 20 s) the variance is known to 11 % (sqrt(2 / 180)); 35 % allowed.
    Read from the samples only: 1 s means leave density^2 / (1 s) of white noise variance.
    Stepped at 50 Hz (the model is the same at any rate)."""
    imu = DEFAULT.imu
    rate = 50
    spec = slow(DEFAULT, rate)
    accel_steps, gyro_steps = [], []
    for seed in range(60):
        suite = SensorSuite(spec, seed=seed, control_rate_hz=rate)
        run = [r.imu for r in (suite.step(still(k / rate), (0.0, 0.0, -G)) for k in range(21 * rate))]
        for axis in range(3):
            for steps, values in ((accel_steps, [s.accel_mps2[axis] for s in run]),
                                  (gyro_steps, [s.gyro_radps[axis] for s in run])):
                steps.append(statistics.fmean(values[20 * rate:]) - statistics.fmean(values[:rate]))
    # Two 1 s means 20 s apart: the walk's variance over 19 s whole plus 2 x 1/3 s within
    # the windows, plus each mean's white noise variance.
    span = 20.0 - 1.0 + 2.0 / 3.0
    for steps, walk, density in ((accel_steps, imu.accel_bias_walk_mps3_per_rt_hz, imu.accel_noise_mps2_per_rt_hz),
                                 (gyro_steps, imu.gyro_bias_walk_radps2_per_rt_hz, imu.gyro_noise_radps_per_rt_hz)):
        expected = walk * walk * span + 2.0 * density * density
        measured = statistics.fmean(x * x for x in steps)
        assert within(measured, expected, 0.35), (measured, expected)


def test_imu_turn_on_bias_spreads_by_its_sigma():
    """300 seeds x 3 axes: the std known to 4 %; 12 % allowed."""
    imu = DEFAULT.imu
    accel, gyro = [], []
    for seed in range(300):
        suite = SensorSuite(DEFAULT, seed=seed)
        accel += suite.accel_bias_mps2
        gyro += suite.gyro_bias_radps
    assert within(math.sqrt(statistics.fmean(a * a for a in accel)), imu.accel_turn_on_bias_mps2, 0.12)
    assert within(math.sqrt(statistics.fmean(g * g for g in gyro)), imu.gyro_turn_on_bias_radps, 0.12)


def test_an_imu_at_its_own_rate_samples_then():
    spec = dataclasses.replace(DEFAULT, imu=dataclasses.replace(DEFAULT.imu, rate_hz=125.0),
                               mag=dataclasses.replace(DEFAULT.mag, rate_hz=25.0))
    run = fly(SensorSuite(spec, seed=1), 100)
    assert [k for k, (_, r, _) in enumerate(run) if r.imu is not None] == list(range(0, 100, 2))
    assert [k for k, (_, r, _) in enumerate(run) if r.mag is not None] == list(range(0, 100, 10))


# --- the ideal spec: the truth ------------------------------------------------------------------


def moving(t_s: float) -> VehicleState:
    q = euler_to_quat(0.3 * math.sin(t_s), -0.2 * math.cos(0.7 * t_s), 1.5 + 0.4 * t_s)
    return VehicleState(t_s, (5.0 * math.sin(0.2 * t_s), 40.0 * t_s, -20.0 - t_s), (1.0, 40.0, -1.0), q,
                        (0.1 * t_s, -0.2, 0.05))


def test_the_ideal_spec_returns_the_truth_exactly():
    """The IMU's truth is the interval's mean (sim.imu_interval), the first sample's the
    instantaneous force and rates given; the others' the state's own."""
    suite = SensorSuite(IDEAL, seed=5)
    geodetic = LocalGeodetic(DEFAULT_HOME)
    field = IDEAL.mag.field_ned_gauss
    force = (0.3, -0.2, -9.5)
    counts = [0, 0, 0, 0]
    previous = None
    for k in range(2 * RATE):
        s = moving(k / RATE)
        r = suite.step(s, force)
        if previous is None:
            assert r.imu.accel_mps2 == force and r.imu.gyro_radps == s.body_rates_radps
        else:
            expected = interval_means(previous.quaternion, previous.velocity_ned_mps, s.quaternion,
                                      s.velocity_ned_mps, s.time_s - previous.time_s, G)
            assert (r.imu.accel_mps2, r.imu.gyro_radps) == expected
        assert r.imu.time_s == s.time_s
        previous = s
        counts[0] += 1
        if r.mag is not None:
            counts[1] += 1
            expected = quat_rotate((s.quaternion[0], *(-c for c in s.quaternion[1:])), field)
            assert r.mag.field_gauss == pytest.approx(expected, abs=1e-15)
        if r.baro is not None:
            counts[2] += 1
            assert r.baro.pressure_altitude_m == DEFAULT_HOME[2] - s.position_ned_m[2]
            assert r.baro.pressure_hpa == pressure_hpa(r.baro.pressure_altitude_m)
        if r.gps is not None:
            counts[3] += 1
            assert r.gps.time_s == s.time_s  # no latency
            assert (r.gps.latitude_deg, r.gps.longitude_deg, r.gps.altitude_m) == geodetic(*s.position_ned_m)
            assert r.gps.velocity_ned_mps == s.velocity_ned_mps
            assert (r.gps.fix_type, r.gps.satellites, r.gps.eph_m) == (3, 12, 0.01)
    assert counts == [2 * RATE, 100, 100, 10]


def test_the_geodetic_conversion_is_pymap3ds():
    """hexlink.geometry.ned_to_geodetic (pymap3d) is the reference, to nanometres."""
    for home in (DEFAULT_HOME, (-33.9, 151.2, 20.0), (78.2, 15.6, 0.0), (0.0, 179.999, -30.0)):
        geodetic = LocalGeodetic(home)
        for n, e, d in ((0.0, 0.0, 0.0), (1500.0, -800.0, -120.0), (-9000.0, 9000.0, 40.0), (3.0, 2.0, -1.0)):
            lat, lon, alt = geodetic(n, e, d)
            ref = ned_to_geodetic(n, e, d, home)
            assert lat == pytest.approx(ref[0], abs=1e-12)
            assert (lon - ref[1] + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-12)
            assert alt == pytest.approx(ref[2], abs=1e-7)


# --- rates, latency, seeds --------------------------------------------------------------------


def test_gps_rate_and_latency_are_exact():
    """5 Hz, 120 ms: a fix every 50th step from step 30 on, each valid 30 steps before."""
    run = fly(SensorSuite(DEFAULT, seed=2), 10 * RATE)
    arrivals = [(k, r.gps) for k, (_, r, _) in enumerate(run) if r.gps is not None]
    assert [k for k, _ in arrivals] == list(range(30, 10 * RATE, 50))
    for k, fix in arrivals:
        assert fix.time_s == (k - 30) / RATE
    assert [k for k, (_, r, _) in enumerate(run) if r.mag is not None] == list(range(0, 10 * RATE, 5))
    assert [k for k, (_, r, _) in enumerate(run) if r.baro is not None] == list(range(0, 10 * RATE, 5))


def test_a_latency_that_is_no_whole_step_arrives_at_the_next_step():
    spec = dataclasses.replace(DEFAULT, gps=dataclasses.replace(DEFAULT.gps, latency_s=0.013, rate_hz=10.0))
    run = fly(SensorSuite(spec, seed=2), RATE)
    assert [k for k, (_, r, _) in enumerate(run) if r.gps is not None] == list(range(4, RATE, 25))


def readings(spec: SensorSpec, seed: int, steps: int = 3 * RATE):
    suite = SensorSuite(spec, seed=seed)
    return [suite.step(moving(k / RATE), (0.1, 0.2, -9.7)) for k in range(steps)]


def test_a_seed_flies_the_same_sensors_and_another_does_not():
    assert readings(DEFAULT, 11) == readings(DEFAULT, 11)
    a, b = readings(DEFAULT, 11), readings(DEFAULT, 12)
    assert all(x.imu != y.imu for x, y in zip(a, b))
    assert [x.gps for x in a if x.gps] != [y.gps for y in b if y.gps]


def test_one_sensors_rate_does_not_change_anothers_noise():
    faster = dataclasses.replace(DEFAULT, gps=dataclasses.replace(DEFAULT.gps, rate_hz=10.0))
    assert [r.imu for r in readings(DEFAULT, 4)] == [r.imu for r in readings(faster, 4)]


def test_time_going_back_starts_the_schedules_again():
    suite = SensorSuite(DEFAULT, seed=1)
    first = [suite.step(still(k / RATE), (0.0, 0.0, -G)) for k in range(RATE)]
    again = [suite.step(still(k / RATE), (0.0, 0.0, -G)) for k in range(RATE)]
    assert [r.gps is None for r in again] == [r.gps is None for r in first]
    assert [r.mag is None for r in again] == [r.mag is None for r in first]


def test_sensors_faster_than_their_sampling_are_refused():
    for section, key in (("mag", "rate_hz"), ("baro", "rate_hz"), ("gps", "rate_hz")):
        spec = dataclasses.replace(DEFAULT, **{section: dataclasses.replace(getattr(DEFAULT, section), **{key: 500.0})})
        with pytest.raises(SensorSpecError, match=f"{section}.rate_hz = 500 is faster"):
            SensorSuite(spec)
    with pytest.raises(SensorSpecError, match="imu.rate_hz = 500 is faster than the 250 Hz control rate"):
        SensorSuite(dataclasses.replace(DEFAULT, imu=dataclasses.replace(DEFAULT.imu, rate_hz=500.0)))
    with pytest.raises(SensorSpecError, match="seed"):
        SensorSuite(DEFAULT, seed=-1)


# --- magnetometer and barometer -----------------------------------------------------------------


def test_magnetometer_noise_and_offset():
    """40 s of 50 Hz: 2000 samples per axis, std to 1.6 %; 6 % allowed. The offset is constant."""
    suite = SensorSuite(DEFAULT, seed=8)
    q = euler_to_quat(0.1, -0.2, 2.0)
    run = fly(suite, 40 * RATE, state=lambda t: still(t, q=q))
    truth = quat_rotate((q[0], -q[1], -q[2], -q[3]), DEFAULT.mag.field_ned_gauss)
    samples = [r.mag.field_gauss for _, r, _ in run if r.mag is not None]
    for axis in range(3):
        errors = [m[axis] - truth[axis] for m in samples]
        assert within(statistics.pstdev(errors), DEFAULT.mag.noise_gauss, 0.06)
        assert statistics.fmean(errors) == pytest.approx(suite.mag_offset_gauss[axis],
                                                        abs=4 * DEFAULT.mag.noise_gauss / math.sqrt(len(errors)))


def test_barometer_noise_and_drift():
    """White noise: 100 s of 50 Hz, residual against the logged drift, std to 1 %, 5 % allowed.
    Drift: a Gauss-Markov process; with a 2 s time constant over 2000 s its lag-one
    regression coefficient is a = exp(-0.02 / 2) (standard error 0.001) and its std the spec's
    (about 3 %; 10 % allowed). Stepped at the baro's 50 Hz."""
    rate = 50
    spec = slow(dataclasses.replace(DEFAULT, baro=dataclasses.replace(DEFAULT.baro, drift_time_constant_s=2.0)), rate)
    suite = SensorSuite(spec, seed=9, control_rate_hz=rate)
    residuals, drifts, samples = [], [], []
    for k in range(2000 * rate):
        drift = suite.baro_drift_m
        baro = suite.step(still(k / rate), (0.0, 0.0, -G)).baro
        residuals.append(baro.pressure_altitude_m - (DEFAULT_HOME[2] + 10.0) - drift)
        drifts.append(drift)
        samples.append(baro)
    assert all(b.pressure_hpa == pressure_hpa(b.pressure_altitude_m) for b in samples)
    assert within(statistics.pstdev(residuals[:5000]), spec.baro.noise_m, 0.05)
    a = sum(x * y for x, y in zip(drifts[1:], drifts[:-1])) / sum(x * x for x in drifts[:-1])
    assert a == pytest.approx(math.exp(-0.02 / 2.0), abs=0.004)
    assert within(statistics.pstdev(drifts[1000:]), spec.baro.drift_m, 0.10)
    assert drifts[0] == 0.0


def test_the_standard_atmosphere():
    assert pressure_hpa(0.0) == 1013.25
    assert pressure_hpa(1000.0) == pytest.approx(898.75, abs=0.02)  # ICAO standard atmosphere table
    assert pressure_hpa(5000.0) == pytest.approx(540.20, abs=0.05)
    for h in (-300.0, 0.0, 488.0, 3000.0, 10_000.0):
        assert pressure_altitude_m(pressure_hpa(h)) == pytest.approx(h, abs=1e-8)


# --- GPS ------------------------------------------------------------------------------------


def gps_run(spec: SensorSpec, seed: int, seconds: float):
    """Fixes of a vehicle at rest, stepping at the GPS rate (the only sensor due then), with
    each fix's NED error (linearised about the truth: metres of error, nanometres off)."""
    rate = spec.gps.rate_hz
    spec = dataclasses.replace(spec, imu=dataclasses.replace(spec.imu, rate_hz=None),
                               mag=dataclasses.replace(spec.mag, rate_hz=rate),
                               baro=dataclasses.replace(spec.baro, rate_hz=rate))
    suite = SensorSuite(spec, seed=seed, control_rate_hz=rate)
    geodetic = LocalGeodetic(DEFAULT_HOME)
    lat0, lon0, alt0 = geodetic(0.0, 0.0, 0.0)
    lat1, lon1, _ = geodetic(1.0, 1.0, 0.0)
    errors, correlated = [], []
    for k in range(int(seconds * rate)):
        r = suite.step(still(k / rate, position=(0.0, 0.0, 0.0)), (0.0, 0.0, -G))
        if r.gps is not None:
            fix = r.gps
            errors.append(((fix.latitude_deg - lat0) / (lat1 - lat0), (fix.longitude_deg - lon0) / (lon1 - lon0),
                           alt0 - fix.altitude_m, *fix.velocity_ned_mps))
            correlated.append(tuple(suite.gps_error_ned_m))
    return errors, correlated


def autocovariance(x: list[float], lag: int) -> float:
    return statistics.fmean(a * b for a, b in zip(x[lag:], x[:len(x) - lag]))


def test_gps_error_is_white_plus_gauss_markov_with_the_time_constant():
    """tau = 2 s (the default's 60 s would need hours), 4 runs of 1500 s at 5 Hz. The fix
    error's autocovariance at lag k >= 1 is sigma_c^2 exp(-k dt / tau) whatever the white
    noise: its ratio at lags 10 and 1 (2 s and 0.2 s) must be exp(-0.9) = 0.41 (standard
    error about 0.03; 0.07 allowed, where tau = 1 s or 4 s give 0.17 and 0.64). At lag 0 it
    adds the white variance."""
    spec = dataclasses.replace(DEFAULT, gps=dataclasses.replace(DEFAULT.gps, correlation_time_s=2.0, latency_s=0.0))
    gps = spec.gps
    ratios, lag0, corr_var, velocity = [], [], [], []
    for seed in range(4):
        errors, correlated = gps_run(spec, seed, 1500.0)
        for axis in range(3):
            series = [e[axis] for e in errors]
            ratios.append(autocovariance(series, 10) / autocovariance(series, 1))
            sigma_c, sigma_w = ((gps.horizontal_correlated_m, gps.horizontal_white_m) if axis < 2
                                else (gps.vertical_correlated_m, gps.vertical_white_m))
            lag0.append(autocovariance(series, 0) / (sigma_c ** 2 + sigma_w ** 2))
            corr_var.append(statistics.fmean(c[axis] ** 2 for c in correlated) / sigma_c ** 2)
            white = [e[axis] - c[axis] for e, c in zip(errors, correlated)]
            assert within(statistics.pstdev(white), sigma_w, 0.05)
            sigma_v = gps.horizontal_velocity_mps if axis < 2 else gps.vertical_velocity_mps
            velocity.append(statistics.pstdev(e[3 + axis] for e in errors) / sigma_v)
    assert statistics.fmean(ratios) == pytest.approx(math.exp(-0.9), abs=0.07)
    assert statistics.fmean(lag0) == pytest.approx(1.0, abs=0.12)
    assert statistics.fmean(corr_var) == pytest.approx(1.0, abs=0.12)
    assert statistics.fmean(velocity) == pytest.approx(1.0, abs=0.03)


def test_the_default_gps_reports_its_accuracy():
    fix = next(r.gps for r in readings(DEFAULT, 1) if r.gps)
    assert (fix.eph_m, fix.epv_m, fix.fix_type, fix.satellites) == (1.24, 1.86, 3, 12)
    g = DEFAULT.gps
    assert fix.eph_m == pytest.approx(math.hypot(g.horizontal_correlated_m, g.horizontal_white_m), abs=0.005)


# --- the true specific force ---------------------------------------------------------------------


def ideal_rotor(name: str):
    return dataclasses.replace(load_airframe(name), motor_time_constant_s=0.0)


def omni_thrusts(up_n: float, forward_n: float = 0.0) -> list[float]:
    """Rotors 1, 2 push up (-z FRD), 3, 4 forward."""
    return [up_n / 2, up_n / 2, forward_n / 2, forward_n / 2, 0.0, 0.0]


@pytest.mark.parametrize("name", ["planar-hex", "omni-hex"])
def test_an_accelerometer_on_the_ground_reads_minus_g_up(name):
    for tau in (0.0, None):
        airframe = ideal_rotor(name) if tau == 0.0 else load_airframe(name)
        plant = PlantModel(airframe)
        assert plant.specific_force_body() == (0.0, 0.0, -airframe.gravity_mps2)
        # Idling rotors, too weak to lift: the ground carries the rest.
        plant.advance([0.3 * airframe.mass_kg * airframe.gravity_mps2 / 6] * 6, 40)
        assert plant.x[2 if name == "omni-hex" else 4] == 0.0
        assert plant.specific_force_body() == pytest.approx((0.0, 0.0, -airframe.gravity_mps2), abs=1e-12)


def one_step_force(plant: PlantModel, thrusts) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(specific_force_body after a control period, the same from the velocity change over
    the last physics step, R^T ((v(t) - v(t - dt)) / dt - g)).

    The last step, because the plant's thrust is piecewise constant: a lagging rotor's
    thrust over the last step is that of its present speed, which moves on at the next
    step; the difference is then the mean of the derivative over that step, off by O(dt)
    of the state's own change.
    """
    plant.advance(thrusts, 3)
    before = plant.vehicle_state()
    plant.advance(thrusts, 1)
    force = plant.specific_force_body()
    now = plant.vehicle_state()
    g = plant.airframe.gravity_mps2
    a = [(v1 - v0) / plant.dt_s for v1, v0 in zip(now.velocity_ned_mps, before.velocity_ned_mps)]
    a[2] -= g
    q = now.quaternion
    return force, quat_rotate((q[0], -q[1], -q[2], -q[3]), a)


@pytest.mark.parametrize("name", ["planar-hex", "omni-hex"])
@pytest.mark.parametrize("lift", [1.0, 1.25])
def test_hover_and_climb(name, lift):
    airframe = ideal_rotor(name)
    weight = airframe.mass_kg * airframe.gravity_mps2
    if name == "planar-hex":
        plant = PlantModel(airframe, state=planar_hex.initial_state((0.0, 0.0, -20.0)))
        thrusts = [lift * weight / 6] * 6
    else:
        plant = PlantModel(airframe, state=omni_hex.initial_state((0.0, 0.0, -20.0)))
        thrusts = omni_thrusts(lift * weight)
    force, differenced = one_step_force(plant, thrusts)
    assert force[0] == pytest.approx(0.0, abs=1e-9) and force[1] == pytest.approx(0.0, abs=1e-9)
    # Climbing slowly, the drag is tiny: thrust / m along -z.
    assert force[2] == pytest.approx(-lift * airframe.gravity_mps2, rel=1e-4)
    assert force == pytest.approx(differenced, abs=1e-4)


def test_tilted_lagging_rotors_in_the_wind():
    """A tilted planar hex under lagging rotors, in a steady wind: the force is the
    derivative's, the velocity change of the integrator agrees to O(dt)."""
    airframe = load_airframe("planar-hex")
    x = planar_hex.initial_state((0.0, 0.0, -30.0), yaw_rad=0.7)
    x[10], x[8], x[1], x[3] = 0.2, -0.1, 2.0, -1.0  # roll, pitch, vn, ve
    w = math.sqrt(1.1 * airframe.mass_kg * airframe.gravity_mps2 / 6 / airframe.thrust_coeff_n_per_radps2)
    plant = PlantModel(airframe, wind=Wind(mean_ned_mps=(4.0, 3.0, 0.0)), state=x, rotor_speeds_radps=[w] * 6)
    force, differenced = one_step_force(plant, [1.3 * airframe.mass_kg * airframe.gravity_mps2 / 6] * 6)
    assert force == pytest.approx(differenced, abs=1e-4)
    assert abs(force[0]) > 0.01  # the drag of the airspeed shows along the body axes


def test_omni_forward_thrust_reads_forward():
    airframe = ideal_rotor("omni-hex")
    plant = PlantModel(airframe, state=omni_hex.initial_state((0.0, 0.0, -20.0), yaw=1.0))
    force, differenced = one_step_force(plant, omni_thrusts(airframe.mass_kg * airframe.gravity_mps2, 2.0))
    assert force[0] == pytest.approx(2.0 / airframe.mass_kg, rel=1e-3)
    assert force == pytest.approx(differenced, abs=1e-4)


@pytest.mark.parametrize("name", ["planar-hex", "omni-hex"])
def test_reading_the_force_changes_nothing(name):
    def flight(read: bool) -> list[float]:
        plant = PlantModel(load_airframe(name), wind=Wind(mean_ned_mps=(2.0, 0.0, 0.0)))
        weight = plant.airframe.mass_kg * plant.airframe.gravity_mps2
        thrusts = [1.2 * weight / 6] * 6 if name == "planar-hex" else omni_thrusts(1.2 * weight, 0.5)
        for _ in range(200):
            plant.advance(thrusts, 4)
            if read:
                plant.specific_force_body()
        return plant.x + plant.rotor_speeds_radps

    assert flight(True) == flight(False)
