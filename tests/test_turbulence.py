"""Issue 12 item 4: wind on both airframes.

* Dryden turbulence (sim/turbulence.py): the standard's intensities and scale lengths, the
  variances and the Dryden autocorrelations of the generated series, its spectrum, its
  determinism (seed, call order, pickling), its axes and its interpolation.
* The omni-hex body drag (sim/omni_hex.py): the derivative against the formula, its
  direction and magnitude, the terminal speed of a fall, a hover in steady wind under both
  seed 001 controllers.
* The options (sim/aero_options.py): one sentence for each bad input, what reaches the
  plant, ``hexsim run --json``.
* The plant's WIND_COV (sim/plant.py) to a pymavlink peer over real UDP when windy, none
  when calm, and into the companion's tlog through the SITL pair.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import pickle
import random
import socket
import struct
import time
from pathlib import Path

import numpy as np
import pytest
from omni_loop import fly, make_controller, without_drag
from sitl_helpers import MISSIONS, Process, free_udp_port, hexsim_command

import sim.cli
from hexlink.airframe import AirframeError, load_airframe
from hexlink.control.lyapunov import LyapunovGains, PoseCommand
from hexlink.geometry import euler_to_quat, quat_to_dcm
from hexlink.link import mavlink
from sim import aero_options, omni_hex
from sim.plant import PLANT_COMPONENT_ID, WIND_COMPONENT_ID, PlantServer
from sim.turbulence import (
    BLOCK_SAMPLES,
    FT_M,
    KNOT_MPS,
    DrydenTurbulence,
    dryden,
    low_altitude_intensities_mps,
    low_altitude_scales_m,
    w20_mps,
)
from sim.wind import CALM, Wind

OMNI = load_airframe("omni-hex")
RATE = 200.0


def _series(turbulence: DrydenTurbulence, seconds: float, rate: float = RATE) -> np.ndarray:
    return np.array([turbulence.at(k / rate) for k in range(round(seconds * rate))])


def _autocorrelation(y: np.ndarray, lag: int) -> float:
    y = y - y.mean()
    return float(np.mean(y[:-lag] * y[lag:]) / np.mean(y * y))


# --- the standard's numbers ------------------------------------------------------------------


def test_low_altitude_scales_and_intensities_are_the_standards():
    """MIL-F-8785C below 1000 ft, worked by hand at 50 ft: 0.177 + 0.000823 * 50 = 0.21815."""
    b = 0.177 + 0.000823 * 50.0
    l_u, l_v, l_w = low_altitude_scales_m(50.0 * FT_M)
    assert l_w == pytest.approx(50.0 * FT_M, rel=1e-12)
    assert l_u == l_v == pytest.approx(50.0 / b ** 1.2 * FT_M, rel=1e-12)
    assert l_u == pytest.approx(94.73, abs=0.01)  # metres (310.8 ft)
    for level, knots in (("light", 15.0), ("moderate", 30.0), ("severe", 45.0)):
        assert w20_mps(level) == pytest.approx(knots * 0.514444, rel=1e-5)
        s_u, s_v, s_w = low_altitude_intensities_mps(level, 50.0 * FT_M)
        assert s_w == pytest.approx(0.1 * knots * KNOT_MPS, rel=1e-12)
        assert s_u == s_v == pytest.approx(s_w / b ** 0.4, rel=1e-12)
    # Floored at 10 ft: the ground itself gives the 10 ft figures.
    assert low_altitude_scales_m(0.0) == low_altitude_scales_m(10.0 * FT_M)
    assert low_altitude_scales_m(0.0)[2] == pytest.approx(3.048)


def test_the_level_sets_v_at_least_w20_along_the_mean_wind():
    calm = dryden("moderate")
    assert calm.airspeed_mps == pytest.approx(30.0 * KNOT_MPS) and calm.heading_rad == 0.0
    windy = dryden("light", (0.0, -12.0, 0.0), 25.0, seed=4)
    assert windy.airspeed_mps == 12.0 and windy.heading_rad == pytest.approx(-math.pi / 2)
    assert windy.scale_m == low_altitude_scales_m(25.0) and windy.seed == 4
    custom = dryden("severe", sigma_mps=(1.0, 2.0, 3.0), scale_m=(4.0, 5.0, 6.0))
    assert custom.sigma_mps == (1.0, 2.0, 3.0) and custom.scale_m == (4.0, 5.0, 6.0)


# --- the generated series --------------------------------------------------------------------


def test_variances_and_autocorrelations_are_drydens():
    """2000 s of a field with 1 s and 0.5 s correlation times: sample std within 4 % of each
    sigma; u's autocorrelation exp(-V tau / L_u), v's and w's (1 - V tau / 2 L) exp(-V tau / L)
    (MIL-F-8785C's spectra transformed), within 0.04 at lags up to three correlation times."""
    sigma, scale, speed = (1.5, 0.8, 0.4), (10.0, 10.0, 5.0), 10.0
    x = _series(DrydenTurbulence(sigma, scale, speed, seed=11), 2000.0)
    np.testing.assert_allclose(x.std(axis=0), sigma, rtol=0.04)
    for axis, kind in ((0, "u"), (1, "v"), (2, "w")):
        t_corr = scale[axis] / speed
        for tau in (0.1, 0.5, 1.0, 1.5, 3.0 * t_corr):
            s = tau / t_corr
            expected = math.exp(-s) if kind == "u" else (1.0 - 0.5 * s) * math.exp(-s)
            measured = _autocorrelation(x[:, axis], round(tau * RATE))
            assert measured == pytest.approx(expected, abs=0.04), (kind, tau)
    # The transverse form crosses zero at tau = 2 T (the longitudinal one never does).
    assert _autocorrelation(x[:, 1], round(2.0 * 1.0 * RATE)) == pytest.approx(0.0, abs=0.04)


def test_the_standards_levels_have_the_standards_variances():
    """Each level at 10 m: sigma_u = sigma_v = 1.8886 sigma_w, sigma_w = 0.1 W20 (within 6 %:
    L_u / V = 8.7 s light, so 4000 s hold 460 correlation times)."""
    for level in ("light", "severe"):
        t = dryden(level, seed=3)
        x = _series(t, 4000.0, rate=20.0)
        np.testing.assert_allclose(x.std(axis=0), t.sigma_mps, rtol=0.06)
        assert t.sigma_mps[0] / t.sigma_mps[2] == pytest.approx(1.8886, abs=1e-4)


def test_spectrum_is_drydens():
    """Averaged periodograms against Phi_u = 2 s^2 L / (pi V) / (1 + (L w / V)^2) and Phi_v =
    s^2 L / (pi V) (1 + 3 (L w / V)^2) / (1 + (L w / V)^2)^2 (one-sided in w, rad/s), in bands
    from 0.2 to 6 times V / L: within 15 %. Read at 20 Hz (every tenth sample: the band is
    far below 10 Hz, so nothing folds back that matters)."""
    sigma, scale, speed, rate, n = (1.0, 1.0, 1.0), (10.0, 10.0, 10.0), 10.0, 20.0, 1024
    x = _series(DrydenTurbulence(sigma, scale, speed, seed=5), 6000.0, rate=rate)
    segments = x[: len(x) // n * n].reshape(-1, n, 3)
    segments = segments - segments.mean(axis=1, keepdims=True)
    window = np.hanning(n)
    spectra = np.abs(np.fft.rfft(segments * window[None, :, None], axis=1)) ** 2
    # One-sided PSD per rad/s: 2 |X|^2 / (sum w^2 * rate) per Hz, over 2 pi.
    psd = 2.0 * spectra.mean(axis=0) / ((window ** 2).sum() * rate) / (2.0 * math.pi)
    omega = 2.0 * math.pi * np.fft.rfftfreq(n, 1.0 / rate)
    x_l = scale[0] * omega / speed
    phi_u = 2.0 * scale[0] / (math.pi * speed) / (1.0 + x_l ** 2)
    phi_v = scale[1] / (math.pi * speed) * (1.0 + 3.0 * x_l ** 2) / (1.0 + x_l ** 2) ** 2
    for low, high in ((0.2, 0.6), (0.6, 2.0), (2.0, 6.0)):
        band = (omega >= low * speed / scale[0]) & (omega < high * speed / scale[0])
        assert band.sum() >= 3
        for axis, phi in ((0, phi_u), (1, phi_v), (2, phi_v)):
            assert psd[band, axis].mean() == pytest.approx(phi[band].mean(), rel=0.15), (low, axis)


def test_the_same_seed_flies_the_same_series_whatever_the_call_order():
    def make(seed=7):
        return DrydenTurbulence((1.0, 0.7, 0.4), (30.0, 30.0, 8.0), 6.0, 0.3, seed)

    times = [k * 0.0371 for k in range(1500)]  # 55 s: many blocks
    forward = [make().at(t) for t in times]
    one = make()
    backward = [one.at(t) for t in reversed(times)][::-1]
    shuffled_times = list(times)
    random.Random(1).shuffle(shuffled_times)
    two = make()
    shuffled = dict(zip(shuffled_times, (two.at(t) for t in shuffled_times)))
    assert backward == forward and [shuffled[t] for t in times] == forward
    # As the RK4 derivative asks for it: t, t + dt/2 (twice), t + dt, step after step.
    three = make()
    rk4 = [(three.at(t), three.at(t + 0.0005), three.at(t + 0.0005), three.at(t + 0.001)) for t in times]
    assert [r[0] for r in rk4] == forward
    assert make(8).at(3.0) != make(7).at(3.0)
    assert make().at(-5.0) == make().at(0.0)  # held before t = 0


def test_it_pickles_and_copies_to_the_same_series():
    t = dryden("moderate", (3.0, 4.0, 0.0), seed=9)
    t.at(100.0)  # blocks generated before pickling must not matter
    for clone in (pickle.loads(pickle.dumps(t)), copy.deepcopy(t)):
        assert clone == t
        assert [clone.at(k * 0.1) for k in range(500)] == [t.at(k * 0.1) for k in range(500)]
    wind = Wind((3.0, 4.0, 0.0), (0.0, 1.0, 0.0), 4.0, t)
    assert pickle.loads(pickle.dumps(wind)) == wind and wind != Wind((3.0, 4.0, 0.0), (0.0, 1.0, 0.0), 4.0)


def test_between_samples_it_is_the_straight_line_and_blocks_join():
    t = DrydenTurbulence((1.0, 1.0, 1.0), (20.0, 20.0, 20.0), 5.0)
    edge = BLOCK_SAMPLES / RATE  # the first sample of the second block
    for t0 in (0.5, edge - 1.0 / RATE):
        a, b = np.array(t.at(t0)), np.array(t.at(t0 + 1.0 / RATE))
        np.testing.assert_allclose(t.at(t0 + 0.25 / RATE), a + 0.25 * (b - a), rtol=1e-12, atol=1e-15)
    # Continuity across the block edge, from either side.
    before, after = np.array(t.at(edge - 1e-9)), np.array(t.at(edge + 1e-9))
    np.testing.assert_allclose(before, after, atol=1e-6)


def test_u_lies_along_the_mean_wind_and_w_is_down():
    """sigma_u >> sigma_v: along the wind the spread is u's, across it v's, down w's."""
    sigma, scale = (2.0, 0.2, 0.5), (10.0, 10.0, 10.0)
    east = _series(DrydenTurbulence(sigma, scale, 10.0, math.pi / 2, seed=2), 400.0)
    north = _series(DrydenTurbulence(sigma, scale, 10.0, 0.0, seed=2), 400.0)
    np.testing.assert_allclose(east[:, 1], north[:, 0], atol=1e-12)  # u: along the wind
    np.testing.assert_allclose(east[:, 0], -north[:, 1], atol=1e-12)  # v: to its right (south of an east wind)
    np.testing.assert_allclose(east[:, 2], north[:, 2], atol=0.0)
    assert north[:, 0].std() > 5.0 * north[:, 1].std()


def test_the_wind_is_mean_plus_gust_plus_turbulence():
    t = dryden("light", seed=1)
    mean, gust = (1.0, 2.0, 0.0), (0.0, 0.5, 0.0)
    for s in (0.0, 1.3, 17.77):
        expected = np.array(Wind(mean, gust, 4.0).at(s)) + np.array(t.at(s))
        np.testing.assert_allclose(Wind(mean, gust, 4.0, t).at(s), expected, rtol=0, atol=1e-15)
    assert CALM.at(3.0) == (0.0, 0.0, 0.0)


# --- the omni-hex body drag ------------------------------------------------------------------


def test_the_bundled_omni_airframe_has_its_body_drag():
    half_rho_c_a = 0.5 * OMNI.air_density_kgpm3 * np.array(
        [OMNI.force_coeff_x * OMNI.area_x_m2, OMNI.force_coeff_y * OMNI.area_y_m2, OMNI.force_coeff_z * OMNI.area_z_m2])
    np.testing.assert_allclose(half_rho_c_a, [-9.6e-3] * 3, rtol=1e-12)


def test_omni_drag_opposes_airspeed_with_the_formulas_magnitude():
    """dv/dt with drag minus dv/dt without is R F / m, F_i = 1/2 rho C_i A_i |u| u_i on the
    body airspeed u = R^T (v - wind); it opposes the airspeed; no moment. Isotropic (the
    bundled frame): exactly against the airspeed, 1/2 rho C A |u|^2 whatever the attitude."""
    rng = np.random.default_rng(4)
    params = OMNI.__class__(area_x_m2=0.01, area_y_m2=0.02, area_z_m2=0.04, force_coeff_y=-1.1)
    for airframe in (params, OMNI):
        k = 0.5 * airframe.air_density_kgpm3 * np.array([airframe.force_coeff_x * airframe.area_x_m2,
                                                         airframe.force_coeff_y * airframe.area_y_m2,
                                                         airframe.force_coeff_z * airframe.area_z_m2])
        for _ in range(20):
            q = rng.normal(size=4)
            q /= np.linalg.norm(q)
            x = [float(v) for v in (*rng.normal(size=3), *(3.0 * rng.normal(size=3)), *q, *rng.normal(size=3))]
            u = rng.uniform(-6, 6, size=6).tolist()
            wind = Wind(tuple(float(v) for v in rng.normal(size=3) * 4.0))
            with_drag = omni_hex.derivative(1.0, x, u, omni_hex.OmniPlantConfig(airframe, wind))
            no_drag = omni_hex.derivative(1.0, x, u, omni_hex.OmniPlantConfig(without_drag(airframe), wind))
            R = np.array(quat_to_dcm(x[6:10]))
            air = np.array(x[3:6]) - np.array(wind.mean_ned_mps)
            body = R.T @ air
            force = k * body * np.linalg.norm(body)
            np.testing.assert_allclose(omni_hex.body_drag(body, airframe), force, rtol=1e-12)
            extra = np.array(with_drag[3:6]) - np.array(no_drag[3:6])
            np.testing.assert_allclose(extra, R @ force / airframe.mass_kg, rtol=1e-9, atol=1e-12)
            assert extra @ air < 0.0  # drag takes energy out of the motion through the air
            assert with_drag[10:13] == no_drag[10:13] and with_drag[:3] == no_drag[:3]
            if airframe is OMNI:
                np.testing.assert_allclose(extra, -9.6e-3 * np.linalg.norm(air) * air / OMNI.mass_kg, rtol=1e-9)
    # Along a body axis the magnitude is exactly 1/2 rho C A |u|^2 / m.
    x = omni_hex.initial_state((0.0, 0.0, -50.0), yaw=0.0)
    x[3] = 5.0
    dx = omni_hex.derivative(0.0, x, [0.0] * 6, omni_hex.OmniPlantConfig(params))
    assert dx[3] == pytest.approx(-0.5 * 1.2 * 0.8 * 0.01 * 25.0 / params.mass_kg, rel=1e-12)


def test_a_falling_omni_vehicle_reaches_its_terminal_speed():
    """sqrt(m g / k) with k = 9.6e-3 N/(m/s)^2: 22.6 m/s, reached within 0.1 % after 25 s."""
    config = omni_hex.OmniPlantConfig(OMNI)
    x = omni_hex.initial_state((0.0, 0.0, -5000.0))
    x[6:10] = euler_to_quat(0.0, 0.0, 0.0)
    for k in range(25_000):
        x = omni_hex.step(k * 0.001, x, [0.0] * 6, config, 0.001)
    terminal = math.sqrt(OMNI.mass_kg * OMNI.gravity_mps2 / 9.6e-3)
    assert x[5] == pytest.approx(terminal, rel=1e-3)
    assert terminal == pytest.approx(22.6, abs=0.05)


@pytest.mark.parametrize("name", ["lyapunov", "lyapunov-di"])
def test_a_steady_wind_pushes_a_hover_downwind_and_the_estimate_holds_it(name):
    """4 m/s from the west: 1/2 rho C A w^2 = 0.154 N. The paper's PD law settles where K1
    r~ balances it, 0.307 m downwind (east); with the disturbance estimate the vehicle holds
    its position within 2 cm through the transient and 1 mm at the end."""
    hover = PoseCommand((0.0, 0.0, -10.0), (1.0, 0.0, 0.0, 0.0))
    trace = fly(make_controller(name, OMNI), OMNI, [(0.0, hover)], 20.0, x0=omni_hex.initial_state((0.0, 0.0, -10.0)),
                wind=Wind((0.0, 4.0, 0.0)))
    x = np.array(trace.x)
    expected = 9.6e-3 * 16.0 / OMNI.mass_kg / LyapunovGains().position_stiffness[1]
    if name == "lyapunov":
        assert x[-1, 1] == pytest.approx(expected, rel=1e-3)
        assert abs(x[-1, 0]) < 1e-6 and abs(x[-1, 2] + 10.0) < 1e-6
    else:
        assert np.abs(x[:, 1]).max() < 0.02 and abs(x[-1, 1]) < 1e-3
    assert trace.saturated == 0


def test_omni_drag_coefficients_are_range_checked(tmp_path):
    path = tmp_path / "pushy.toml"
    path.write_text('kind = "omni-hex"\n[aero]\nforce_coeff_x = 0.5\n')
    with pytest.raises(AirframeError, match=r"force_coeff_x = 0\.5 is outside its sensible range -2 \.\. 0"):
        load_airframe(path)
    path.write_text('kind = "omni-hex"\n[aero]\narea_z_m2 = -1\n')
    with pytest.raises(AirframeError, match="area_z_m2"):
        load_airframe(path)


def test_calm_air_costs_the_omni_table_little():
    """The seed 001 mission with the body drag: the paper's bounds still hold (settling
    6.5 s position, 7.5 s attitude, no overshoot, final errors under 1 cm / 0.5 deg)."""
    from sim.closed_loop import RunConfig, fly_omni
    from sim.run_command import _load_waypoints

    waypoints = _load_waypoints(str(MISSIONS / "seed001_mission.plan"), "omni-hex", True, 1)
    for name in ("lyapunov", "lyapunov-di"):
        result = fly_omni(waypoints, name, OMNI, RunConfig(), timed_s=10.0)
        assert result.status.value == "completed"
        for m in result.segments:
            assert (m.position_settling_s or 0.0) <= 6.5 and (m.attitude_settling_s or 0.0) <= 7.5
            assert (m.position_overshoot_pct or 0.0) < 2.0 and (m.attitude_overshoot_pct or 0.0) < 2.0
            assert m.final_position_error_m < 0.01 and m.final_attitude_error_deg < 0.5


# --- the options -----------------------------------------------------------------------------


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    aero_options.add_arguments(parser)
    return parser.parse_args(list(argv))


PLANAR = str(MISSIONS / "seed000_test1.plan")
OMNI_MISSION = str(MISSIONS / "seed001_mission.plan")


@pytest.mark.parametrize(("argv", "sentence"), [
    (["--turbulence", "gale"], "--turbulence takes light, moderate or severe, not 'gale'"),
    (["--turbulence-sigma", "1"], ("--turbulence-sigma sets the turbulence of --turbulence: give --turbulence "
                                  "light|moderate|severe too")),
    (["--turbulence-seed", "3"], "--turbulence-seed sets the turbulence of --turbulence"),
    (["--turbulence", "light", "--turbulence-sigma=-1"], ("--turbulence-sigma takes one number or three (U,V,W), "
                                                         "intensities in m/s, each 0 or more")),
    (["--turbulence", "light", "--turbulence-sigma", "1,nan,1"], "--turbulence-sigma takes one number or three"),
    (["--turbulence", "light", "--turbulence-sigma", "1,2"], "'1,2'"),
    (["--turbulence", "light", "--turbulence-scale", "0"], ("--turbulence-scale takes one number or three (U,V,W), "
                                                           "scale lengths in metres, each positive")),
    (["--turbulence", "light", "--turbulence-scale", "10,inf,10"], "--turbulence-scale"),
    (["--turbulence", "light", "--turbulence-height", "400"], "--turbulence-height takes metres from 0 to 304.8"),
    (["--turbulence", "light", "--turbulence-height=-1"], "--turbulence-height takes metres from 0 to 304.8"),
    (["--turbulence", "light", "--turbulence-height", "nan"], "--turbulence-height takes a finite number"),
    (["--turbulence", "light", "--turbulence-seed=-2"], "--turbulence-seed takes a whole number 0 or more, not '-2'"),
    (["--turbulence", "light", "--turbulence-seed", "1.5"], "--turbulence-seed takes a whole number 0 or more"),
])
@pytest.mark.parametrize("mission", [PLANAR, OMNI_MISSION])
def test_bad_turbulence_options_are_one_sentence(capsys, argv, sentence, mission):
    airframe = ["--airframe", "omni-hex"] if mission == OMNI_MISSION else []
    assert sim.cli.main(["run", mission, *airframe, "--json", *argv]) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line]
    assert len(lines) == 1 and lines[0].startswith("hexsim: error: ")
    assert sentence in lines[0] and ". " not in lines[0]


def test_the_omni_airframe_takes_wind_but_not_velocity_products(capsys):
    assert sim.cli.main(["run", OMNI_MISSION, "--airframe", "omni-hex", "--json", "--velocity-products"]) == 2
    assert capsys.readouterr().err.strip() == ("hexsim: error: --velocity-products acts on seed 000's eq. 5 terms of "
                                              "the planar-hex plant; the omni-hex plant has none")
    wind = aero_options.wind(_args("--wind", "0,5,0", "--gust", "1,0,0", "--turbulence", "light"))
    assert wind.turbulence is not None and wind.turbulence.heading_rad == pytest.approx(math.pi / 2)


def test_the_options_reach_a_plant_command_line_and_describe_the_same_wind():
    args = _args("--wind=3,0,0", "--turbulence", "severe", "--turbulence-sigma", "1,2,3", "--turbulence-scale", "40",
                 "--turbulence-height", "20", "--turbulence-seed", "5")
    argv = aero_options.plant_argv(args)
    assert argv == ["--wind=3,0,0", "--turbulence=severe", "--turbulence-sigma=1,2,3", "--turbulence-scale=40",
                    "--turbulence-height=20", "--turbulence-seed=5"]
    assert aero_options.wind(_args(*argv)) == aero_options.wind(args)
    t = aero_options.wind(args).turbulence
    assert t == DrydenTurbulence((1.0, 2.0, 3.0), (40.0, 40.0, 40.0), 45.0 * KNOT_MPS, 0.0, 5)
    assert aero_options.wind(_args("--turbulence", "light")).turbulence.seed == 0  # the default seed
    assert aero_options.turbulence_summary(_args()) is None


def test_hexsim_run_json_reports_the_turbulence(capsys):
    argv = ["run", OMNI_MISSION, "--airframe", "omni-hex", "--timed", "10", "--max-time", "2", "--json",
            "--wind", "0,4,0", "--turbulence", "light", "--turbulence-seed", "3"]
    sim.cli.main(argv)
    first = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    t = first["turbulence"]
    assert t["level"] == "light" and t["seed"] == 3 and t["height_m"] == 10.0
    assert t["sigma_uvw_mps"] == pytest.approx([1.4574, 1.4574, 0.7717], abs=1e-4)
    assert t["scale_uvw_m"] == pytest.approx([67.366, 67.366, 10.0], abs=1e-3)
    assert t["airspeed_mps"] == pytest.approx(15.0 * KNOT_MPS, abs=1e-4) and t["u_direction_deg"] == 90.0
    sim.cli.main(argv)
    again = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in ("wall_s", "realtime_factor"):
        first.pop(key), again.pop(key)
    assert again == first  # the same seed re-flies identically
    sim.cli.main(argv[:-1] + ["4"])
    other = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert other["offset_m"] != first["offset_m"]


# --- WIND_COV: the plant tells the log the true wind ---------------------------------------


_WIND_COV_ID = mavlink.MAVLINK_MSG_ID_WIND_COV


def _fly_plant_over_udp(*plant_args: str, states: int = 60) -> list:
    """``hexsim plant --lockstep`` with a pymavlink peer on a real UDP socket: hover
    controls for ``states`` states; every message the plant sent, decoded, in order."""
    port = free_udp_port()
    peer = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    parser = mavlink.MAVLink(None)
    received = []
    with Process(hexsim_command("plant", "--lockstep", "--port", str(port), "--airframe", "omni-hex",
                                *plant_args)) as plant, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        plant.wait_line(r"listening on", 20.0)
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(0.2)
        target = ("127.0.0.1", port)
        sock.sendto(peer.heartbeat_encode(18, 8, 0, 0, 0).pack(peer), target)
        hover = OMNI.mass_kg * OMNI.gravity_mps2 / 2.0 / OMNI.thrust_max_n
        answered = -1
        deadline = time.monotonic() + 30.0
        while answered < (states - 1) * 4000:
            assert time.monotonic() < deadline, "the plant stopped answering"
            try:
                data = sock.recv(65535)
            except TimeoutError:
                continue
            for msg in parser.parse_buffer(data) or []:
                received.append(msg)
                if msg.get_type() == "ODOMETRY" and msg.time_usec > answered:
                    answered = msg.time_usec
                    controls = [hover, hover] + [0.0] * 14
                    sock.sendto(peer.hil_actuator_controls_encode(msg.time_usec, controls, 128, 1).pack(peer), target)
    return received


def test_a_windy_plant_sends_the_true_wind_as_wind_cov_to_a_pymavlink_peer():
    options = ("--wind=1,4,0", "--gust=0,1,0", "--gust-period=3", "--turbulence=moderate", "--turbulence-seed=6")
    received = _fly_plant_over_udp(*options)
    winds = [m for m in received if m.get_msgId() == _WIND_COV_ID]
    states = [m for m in received if m.get_type() == "ODOMETRY"]
    assert len(winds) == len(states) >= 60  # one per state datagram, re-sends included
    truth = aero_options.wind(_args(*options))
    f32 = lambda v: struct.unpack("<f", struct.pack("<f", v))[0]
    for m in winds:
        assert m.get_srcComponent() == WIND_COMPONENT_ID != PLANT_COMPONENT_ID
        expected = truth.at(m.time_usec / 1e6)
        assert (m.wind_x, m.wind_y, m.wind_z) == tuple(f32(v) for v in expected)
        assert math.isnan(m.var_horiz) and math.isnan(m.var_vert)
        assert m.horiz_accuracy == m.vert_accuracy == 0.0 and m.wind_alt == pytest.approx(488.0)
    assert len({m.wind_y for m in winds}) > 50  # the gust and the turbulence move it
    assert all(m.get_srcComponent() == PLANT_COMPONENT_ID for m in states)
    # Its own component, its own sequence: one number more per new state (a re-sent
    # datagram is the same bytes).
    seqs = list({m.time_usec: m.get_seq() for m in winds}.values())
    assert seqs == [k & 0xFF for k in range(len(seqs))]


def test_a_calm_plant_sends_no_wind_cov():
    received = _fly_plant_over_udp(states=30)
    assert [m for m in received if m.get_type() == "ODOMETRY"]
    assert not [m for m in received if m.get_msgId() == _WIND_COV_ID]
    assert {m.get_srcComponent() for m in received} == {PLANT_COMPONENT_ID}


def test_sans_io_plant_state_datagram_ends_with_wind_cov_only_when_windy():
    calm = PlantServer(OMNI, lockstep=True, wind=Wind())  # equal to CALM: calm
    windy = PlantServer(OMNI, lockstep=True, wind=Wind((0.0, 2.0, 0.0)))
    parser = mavlink.MAVLink(None)
    assert [m.get_type() for m in parser.parse_buffer(calm._pack_state())] == ["ODOMETRY", "HIL_STATE_QUATERNION"]
    assert [m.get_type() for m in parser.parse_buffer(windy._pack_state())] == [
        "ODOMETRY", "HIL_STATE_QUATERNION", "WIND_COV"]


def test_the_sitl_pair_logs_the_wind_and_flies_as_in_process_in_the_same_turbulence(tmp_path):
    """hexlink sitl --turbulence reaches the plant process: the omni pair in lockstep flies as
    the in-process run in the same air (offsets within 1 mm), and the companion's tlog holds
    the plant's WIND_COV, one per state."""
    from hexlink.mission.files import load_mission
    from hexlink.navigation import mission_to_waypoints
    from hexlink.tlog import read_tlog
    from sim.closed_loop import RunConfig, fly_omni
    from sim.sitl import SitlOptions, fly_sitl

    options = ("--wind=0,3,0", "--turbulence=light", "--turbulence-seed=2")
    wind = aero_options.wind(_args(*options))
    mission = load_mission(MISSIONS / "seed001_mission.plan")
    log = tmp_path / "windy.tlog"
    sitl = fly_sitl(mission, OMNI, "omni-hex", "lyapunov-di",
                    SitlOptions(lockstep=True, gcs_port=free_udp_port(), extra_plant_args=options,
                                log_path=str(log))).result
    reference = fly_omni(mission_to_waypoints(mission), "lyapunov-di", OMNI, RunConfig(wind=wind))
    calm = fly_omni(mission_to_waypoints(mission), "lyapunov-di", OMNI, RunConfig())
    assert sitl.status.value == reference.status.value == "completed"
    assert abs(sitl.flight_time_s - reference.flight_time_s) <= 0.004 + 1e-9
    for name in ("mean", "std", "max"):
        assert abs(getattr(sitl.offset, name) - getattr(reference.offset, name)) <= 1e-3, name
    assert abs(reference.offset.max - calm.offset.max) > 1e-3  # the air does act
    messages = [msg for _, msg in read_tlog(log)]
    winds = [m for m in messages if m.get_type() == "WIND_COV"]
    states = [m for m in messages if m.get_type() == "ODOMETRY"]
    assert winds and len(winds) == len(states)
    assert all(m.get_srcComponent() == WIND_COMPONENT_ID for m in winds)
    m = winds[len(winds) // 2]
    assert (m.wind_x, m.wind_y, m.wind_z) == pytest.approx(wind.at(m.time_usec / 1e6), rel=1e-6)


def test_the_golden_log_recorder_sees_no_wind(tmp_path):
    """Calm air adds nothing: the golden logs hold no WIND_COV (they are checked byte for
    byte by ``tests/make_golden_logs.py --check``)."""
    from hexlink.tlog import read_tlog

    data = Path(__file__).resolve().parent / "data"
    for log in sorted(data.glob("*.tlog")):
        assert not [m for _, m in read_tlog(log) if m.get_type() == "WIND_COV"], log.name
