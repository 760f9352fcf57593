"""hexlink.report: the offset figure of merit from a log, the plots, and the CLI."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm
from sitl_helpers import hexlink_command

from hexlink.cli import main
from hexlink.geometry import ned_to_geodetic
from hexlink.log_offsets import (
    DEFAULT_RATE_HZ,
    first_motion_index,
    reach_indices,
    trajectory_offsets,
)
from hexlink.mission.items import Mission, MissionItem
from hexlink.navigation import mission_to_waypoints
from hexlink.report import make_report
from hexlink.tlog import TlogWriter

SHARED_TLOGS = Path(__file__).resolve().parents[2] / "shared" / "tlogs"
needs_shared = pytest.mark.skipif(not SHARED_TLOGS.is_dir(),
                                  reason=f"shared third-party logs not found at {SHARED_TLOGS}")
SHARED_LOGS = ["ardupilot_sitl_copter_a.tlog", "ardupilot_sitl_copter_b.tlog"]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

HOME_E7 = (473977420, 85455940)  # as HOME_POSITION carries it, degE7
HOME = (HOME_E7[0] / 1e7, HOME_E7[1] / 1e7, 488.0)  # lat deg, lon deg, alt AMSL m
T0_US = 1_700_000_000_000_000
RATE_HZ = 50.0
SPEED = 2.0  # m/s along the path
BUMP_M = 0.3  # peak sideways offset on leg 1
BUMP_FROM_M, BUMP_LENGTH_M = 10.0, 20.0  # along leg 1
REST_S = 1.0  # on the ground before first motion
HOLD_S = 2.0  # at the last waypoint


def _l_mission() -> tuple[MissionItem, ...]:
    """Take off to 10 m, 40 m north, then 30 m east: an L, in global relative frame 6.

    Latitude and longitude are rounded to degE7 (about 1 cm) as MISSION_ITEM_INT carries
    them, so the log's waypoints are exactly these.
    """
    def global_item(command: int, north: float, east: float) -> MissionItem:
        lat, lon, _ = ned_to_geodetic(north, east, 0.0, HOME)
        return MissionItem(command=command, frame=6, x=round(lat * 1e7) / 1e7,
                           y=round(lon * 1e7) / 1e7, z=10.0, param2=0.0)
    return (global_item(22, 0.0, 0.0), global_item(16, 40.0, 0.0), global_item(16, 40.0, 30.0))


def _bump(s: np.ndarray) -> np.ndarray:
    """Sideways offset (m) at distance s (m) along leg 1: 0.3 sin^2 over 20 m."""
    u = (s - BUMP_FROM_M) / BUMP_LENGTH_M
    return np.where((u >= 0) & (u <= 1), BUMP_M * np.sin(np.pi * u) ** 2, 0.0)


def _flown_path(waypoints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions at 50 Hz: rest, climb, leg 1 with a bump pushed away from leg 2, leg 2."""
    start = np.zeros(3)
    vertices = np.vstack([start, waypoints])
    lengths = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
    step = SPEED / RATE_HZ
    rest = np.zeros((int(REST_S * RATE_HZ), 3))
    distance = np.arange(0.0, lengths.sum(), step)
    along = []
    for s in distance:
        leg = min(int(np.searchsorted(np.cumsum(lengths), s, side="right")), len(lengths) - 1)
        into = s - np.concatenate([[0.0], np.cumsum(lengths)])[leg]
        direction = (vertices[leg + 1] - vertices[leg]) / lengths[leg]
        point = vertices[leg] + into * direction
        if leg == 1:  # leg 1 runs north; push west, away from leg 2 which runs east
            sideways = np.cross(direction, [0.0, 0.0, 1.0])
            sideways /= np.linalg.norm(sideways)
            point = point + _bump(np.array(into)) * sideways
        along.append(point)
    hold = np.repeat(vertices[-1][None, :], int(HOLD_S * RATE_HZ), axis=0)
    positions = np.vstack([rest, along, hold])
    return np.arange(len(positions)) / RATE_HZ, positions


def _write_synthetic(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """A PX4-like log of the L mission; returns the mission's NED waypoints and leg lengths."""
    items = _l_mission()
    waypoints = np.array([w.position_ned_m for w in mission_to_waypoints(Mission(items, HOME))])
    times, positions = _flown_path(waypoints)
    vehicle = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = apm.MAVLink(None, srcSystem=255, srcComponent=190)
    with TlogWriter(path) as log:
        log.write(vehicle.heartbeat_encode(13, 12, 1, 0, 3), T0_US)
        home = vehicle.home_position_encode(*HOME_E7, round(HOME[2] * 1000), 0, 0, 0,
                                            [1, 0, 0, 0], 0, 0, 0)
        log.write(home, T0_US + 10)
        log.write(gcs.mission_count_encode(1, 1, len(items)), T0_US + 20)
        for seq, item in enumerate(items):
            msg = gcs.mission_item_int_encode(1, 1, seq, item.frame, item.command, 0, 1,
                                              0.0, item.param2, 0.0, math.nan,
                                              round(item.x * 1e7), round(item.y * 1e7), item.z)
            log.write(msg, T0_US + 30 + seq)
        for k, (t, p) in enumerate(zip(times, positions)):
            t_us = T0_US + 1000 + round(t * 1e6)
            log.write(vehicle.local_position_ned_encode(k * 20, *p, 0, 0, 0), t_us)
            log.write(vehicle.attitude_encode(k * 20, 0.01, -0.02, 0.1 * t, 0, 0, 0), t_us + 1)
            controls = [0.5 + 0.01 * m for m in range(6)] + [0.0] * 10
            log.write(vehicle.hil_actuator_controls_encode(round(t * 1e6), controls, 1, 1), t_us + 2)
    lengths = np.linalg.norm(np.diff(np.vstack([np.zeros(3), waypoints]), axis=0), axis=1)
    return waypoints, lengths


@pytest.fixture(scope="module")
def synthetic_log(tmp_path_factory) -> tuple[Path, np.ndarray, np.ndarray]:
    path = tmp_path_factory.mktemp("synthetic") / "l_mission.tlog"
    waypoints, lengths = _write_synthetic(path)
    return path, waypoints, lengths


# -- the offset -----------------------------------------------------------------------


def test_synthetic_offset_matches_the_analytic_value(synthetic_log, tmp_path):
    path, waypoints, lengths = synthetic_log
    result = make_report(path, tmp_path / "l.png")
    # Window: from first motion until within 0.5 m of the last waypoint, at 2 m/s.
    window_s = (lengths.sum() - 0.5) / SPEED
    bump_s = BUMP_LENGTH_M / SPEED
    mean = BUMP_M * 0.5 * bump_s / window_s  # mean of sin^2 is 1/2
    mean_square = BUMP_M ** 2 * 0.375 * bump_s / window_s  # mean of sin^4 is 3/8
    offset = result["offset_m"]
    assert offset["max"] == pytest.approx(BUMP_M, abs=0.01)
    assert offset["mean"] == pytest.approx(mean, abs=0.01)
    assert offset["std"] == pytest.approx(math.sqrt(mean_square - mean ** 2), abs=0.01)
    # The 1 cm the brief allows is loose; the method is far better than that.
    assert offset["max"] == pytest.approx(BUMP_M, abs=1e-4)
    assert offset["mean"] == pytest.approx(mean, abs=1e-4)
    assert result["waypoints"] == 3
    np.testing.assert_allclose(result["waypoints_ned_m"], waypoints, atol=1e-3)
    assert result["offset_window_s"][0] == pytest.approx(0.001 + REST_S, abs=1e-6)
    assert result["offset_samples"] == pytest.approx(window_s * RATE_HZ, abs=2)
    assert result["last_waypoint_reached"] is True
    assert result["source"] == {"position": "LOCAL_POSITION_NED", "attitude": "ATTITUDE",
                                "motors": "HIL_ACTUATOR_CONTROLS", "home": "HOME_POSITION",
                                "mission": "MISSION_ITEM_INT"}
    assert (tmp_path / "l.png").read_bytes()[:8] == PNG_SIGNATURE


def test_first_motion_starts_at_the_last_resting_sample():
    position = np.zeros((10, 3))
    position[5:, 0] = 0.04 * np.arange(1, 6)  # leaves after sample 4
    assert first_motion_index(position) == 4
    assert first_motion_index(np.zeros((5, 3))) is None


def test_a_mission_back_to_the_start_is_not_done_at_take_off():
    # Out 10 m north and back: the last waypoint (the start) is "reached" only on return.
    time_s = np.arange(0, 21) * 1.0
    north = np.concatenate([np.arange(0, 11), np.arange(9, -1, -1)]).astype(float)
    position = np.column_stack([north, np.zeros(21), np.zeros(21)])
    waypoints = np.array([[10.0, 0, 0], [0.0, 0, 0]])
    indices, reached = reach_indices(position, waypoints, np.array([0.5, 0.5]))
    assert list(indices) == [10, 20] and reached.all()
    trace = trajectory_offsets(time_s, position, waypoints, np.array([0.5, 0.5]), rate_hz=10.0)
    assert trace.time_s[-1] == pytest.approx(19.5)  # 0.5 m from the start: reached
    assert trace.summary.max == pytest.approx(0.0, abs=1e-12)


def test_an_unreached_waypoint_ends_at_the_closest_approach():
    time_s = np.arange(0, 11) * 1.0
    position = np.column_stack([np.arange(0, 11) * 1.0, np.zeros(11), np.zeros(11)])
    position[6:, 0] = 5.0 - np.arange(1, 6) * 0.5  # turns back 5 m short of the waypoint
    trace = trajectory_offsets(time_s, position, np.array([[8.0, 0, 0]]), np.array([0.5]))
    assert not trace.reached_last
    assert trace.time_s[-1] == pytest.approx(5.0)


# -- logs without missions, the shared logs, the CLI ----------------------------------


def _track_only_log(path: Path) -> Path:
    vehicle = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    with TlogWriter(path) as log:
        for k in range(50):
            log.write(vehicle.local_position_ned_encode(k * 20, 0.1 * k, 0, -1, 0, 0, 0), 20_000 * k)
    return path


def test_ardupilot_mission_leaves_out_home_and_unflown_commands(tmp_path):
    vehicle = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = apm.MAVLink(None, srcSystem=255, srcComponent=190)
    lat, lon, _ = ned_to_geodetic(20.0, 0.0, 0.0, HOME)
    items = [  # seq: frame, command, x, y, z
        (0, 16, *HOME_E7, HOME[2]),  # ArduPilot's home, AMSL
        (3, 22, 0, 0, 5.0),
        (0, 183, 0, 0, 0.0),  # DO_SET_SERVO
        (3, 16, round(lat * 1e7), round(lon * 1e7), 5.0),
    ]
    path = tmp_path / "ardupilot.tlog"
    with TlogWriter(path) as log:
        log.write(vehicle.heartbeat_encode(2, 3, 81, 0, 4), 0)
        log.write(vehicle.home_position_encode(*HOME_E7, 488_000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0), 1)
        log.write(vehicle.mission_count_encode(255, 190, len(items)), 2)
        for seq, (frame, command, x, y, z) in enumerate(items):
            log.write(vehicle.mission_item_int_encode(255, 190, seq, frame, command, 0, 1,
                                                      0, 0, 0, 0, x, y, z), 3 + seq)
        for k in range(101):  # up 5 m, then 20 m north, 1 m east of the line
            p = (0, 0, -0.1 * k) if k <= 50 else (0.4 * (k - 50), 1.0, -5.0)
            log.write(vehicle.local_position_ned_encode(k, *p, 0, 0, 0), 100_000 * (k + 1))
        log.write(gcs.heartbeat_encode(6, 8, 0, 0, 0), 20_000_000)
    result = make_report(path, None)
    assert result["waypoints"] == 2
    np.testing.assert_allclose(result["waypoints_ned_m"], [[0, 0, -5], [20, 0, -5]], atol=0.01)
    assert result["offset_m"]["max"] == pytest.approx(1.0, abs=0.01)
    assert any("item 0" in n for n in result["notes"])
    # DO_SET_SERVO is a payload item: the vehicle passes it over in flight, and so does the
    # report's line (docs/missions.md#payload-items).
    assert any("1 mission items for a payload" in n for n in result["notes"])


def test_log_without_mission_plots_the_track_and_says_so(tmp_path, capsys):
    log = _track_only_log(tmp_path / "track.tlog")
    png = tmp_path / "track.png"
    assert main(["report", str(log), "-o", str(png), "--json"]) == 0
    out, err = capsys.readouterr()
    result = json.loads(out)
    assert result["offset_m"] is None and result["samples"] == 50
    assert result["duration_s"] == pytest.approx(0.98)
    assert "no offset: the log holds no mission" in err
    assert png.read_bytes()[:8] == PNG_SIGNATURE


def test_readable_summary_without_json(synthetic_log, capsys):
    path, _, _ = synthetic_log
    assert main(["report", str(path)]) == 0
    out, _ = capsys.readouterr()
    assert "offset    mean 0.038 m" in out and "max 0.300 m" in out


@needs_shared
@pytest.mark.parametrize("name", SHARED_LOGS)
def test_shared_logs_report(name, tmp_path, capsys):
    png = tmp_path / f"{name}.png"
    assert main(["report", str(SHARED_TLOGS / name), "-o", str(png), "--json"]) == 0
    out, err = capsys.readouterr()
    result = json.loads(out)
    # LOCAL_POSITION_NED starts late in both (ArduPilot sends it once its EKF has an
    # origin); the global one covers the whole flight, and the report says so.
    assert result["samples"] > 10 and result["source"]["position"] == "GLOBAL_POSITION_INT"
    coverage = result["position_coverage"]
    assert coverage["GLOBAL_POSITION_INT"] > 0.99 and coverage["LOCAL_POSITION_NED"] < 0.8
    assert any(note.startswith("the track is GLOBAL_POSITION_INT about HOME_POSITION")
               for note in result["notes"])
    assert "the track is GLOBAL_POSITION_INT" in err
    assert result["offset_m"] is None and "no mission" in err
    assert png.read_bytes()[:8] == PNG_SIGNATURE and png.stat().st_size > 50_000
    # A plotted track: the top view has a line through every track sample.
    import matplotlib.image

    image = matplotlib.image.imread(png)
    assert image.shape[0] > 1000 and image[..., :3].std() > 0.05


def _write_late_local(path: Path, local_from_s: float | None) -> np.ndarray:
    """The L mission flown, with GLOBAL_POSITION_INT at 10 Hz throughout and
    LOCAL_POSITION_NED only from ``local_from_s`` on (None: throughout), as ArduPilot logs
    it; the local frame's origin is 1 m south of home (HOME_POSITION says so). Returns the
    flown positions at 10 Hz."""
    items = _l_mission()
    waypoints = np.array([w.position_ned_m for w in mission_to_waypoints(Mission(items, HOME))])
    times, positions = _flown_path(waypoints)
    vehicle = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = apm.MAVLink(None, srcSystem=255, srcComponent=190)
    with TlogWriter(path) as log:
        log.write(vehicle.heartbeat_encode(2, 3, 1, 0, 3), T0_US)  # ArduPilot copter
        log.write(vehicle.home_position_encode(*HOME_E7, round(HOME[2] * 1000), 1.0, 0, 0,
                                               [1, 0, 0, 0], 0, 0, 0), T0_US + 10)
        log.write(gcs.mission_count_encode(1, 1, len(items) + 1), T0_US + 20)
        log.write(gcs.mission_item_int_encode(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, *HOME_E7, 0.0),
                  T0_US + 21)  # ArduPilot's item 0: its home
        for seq, item in enumerate(items, start=1):
            msg = gcs.mission_item_int_encode(1, 1, seq, item.frame, item.command, 0, 1, 0.0,
                                              item.param2, 0.0, math.nan, round(item.x * 1e7),
                                              round(item.y * 1e7), item.z)
            log.write(msg, T0_US + 30 + seq)
        for k in range(0, len(times), 5):
            t, p = times[k], positions[k]
            t_us = T0_US + 1000 + round(t * 1e6)
            lat, lon, alt = ned_to_geodetic(*p, HOME)
            log.write(vehicle.global_position_int_encode(round(t * 1e3), round(lat * 1e7),
                                                         round(lon * 1e7), round(alt * 1e3),
                                                         round(-p[2] * 1e3), 0, 0, 0, 0), t_us)
            if local_from_s is None or t >= local_from_s:
                local = p + np.array([1.0, 0.0, 0.0])  # about the EKF origin, 1 m south of home
                log.write(vehicle.local_position_ned_encode(round(t * 1e3), *local, 0, 0, 0), t_us + 1)
    return positions[::5]


@pytest.mark.parametrize("local_from_s", [None, 12.0])
def test_the_track_is_the_position_source_that_covers_the_flight(tmp_path, local_from_s):
    path = tmp_path / "late_local.tlog"
    flown = _write_late_local(path, local_from_s)
    result = make_report(path)
    coverage = result["position_coverage"]
    assert coverage["GLOBAL_POSITION_INT"] == 1.0
    if local_from_s is None:  # both cover it: the local one, as the vehicle reports it
        assert result["source"]["position"] == "LOCAL_POSITION_NED"
        assert coverage["LOCAL_POSITION_NED"] > 0.99
        assert not any("the track is" in note for note in result["notes"])
    else:
        assert result["source"]["position"] == "GLOBAL_POSITION_INT"
        assert coverage["LOCAL_POSITION_NED"] < 0.75
        assert (f"the track is GLOBAL_POSITION_INT about HOME_POSITION: LOCAL_POSITION_NED covers "
                f"only {coverage['LOCAL_POSITION_NED']:.0%} of the flight, GLOBAL_POSITION_INT 100%"
                in result["notes"])
    # Either way the whole flight, about home, from rest to the last waypoint.
    assert result["samples"] == len(flown)
    assert result["last_waypoint_reached"] is True and result["waypoints"] == 3
    assert result["offset_m"]["max"] == pytest.approx(BUMP_M, abs=0.02)


def _bad_input(tmp_path: Path, case: str) -> Path:
    path = tmp_path / {"plan": "mission.plan", "text": "notes.txt"}.get(case, f"{case}.tlog")
    if case == "empty":
        path.write_bytes(b"")
    elif case == "text":
        path.write_text("flight notes: it flew well\n" * 20)
    elif case == "plan":
        path.write_text(json.dumps({"fileType": "Plan", "version": 1,
                                    "mission": {"items": [], "plannedHomePosition": list(HOME)}}))
    elif case == "random":
        path.write_bytes(np.random.default_rng(3).integers(0, 256, 50_000, dtype=np.uint8).tobytes())
    return path


@pytest.mark.parametrize("case", ["missing", "empty", "text", "plan", "random"])
def test_bad_inputs_give_one_sentence_and_exit_2(tmp_path, capsys, case):
    path = _bad_input(tmp_path, case)
    assert main(["report", str(path), "-o", str(tmp_path / "out.png")]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith("hexlink: error: ") and err.count("\n") == 1
    assert str(path) in err and "Traceback" not in err
    assert not (tmp_path / "out.png").exists()


def test_bad_input_in_a_real_process_has_no_traceback(tmp_path):
    path = _bad_input(tmp_path, "random")
    result = subprocess.run(hexlink_command("report", str(path), "-o", str(tmp_path / "x.png")),
                            capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and "not a MAVLink telemetry log" in result.stderr


def test_bad_options_are_user_errors(synthetic_log, tmp_path, capsys):
    path, _, _ = synthetic_log
    assert main(["report", str(path), "-o", str(tmp_path / "no" / "such" / "dir.png")]) == 2
    assert main(["report", str(path), "-o", str(path)]) == 2
    assert main(["report", str(path), "--rate", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("hexlink: error: ") == 3 and "Traceback" not in err
    assert DEFAULT_RATE_HZ == RATE_HZ
