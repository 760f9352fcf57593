"""Mission files: .plan and QGC WPL 110 round trips, the bundled missions, bad files."""

from __future__ import annotations

import importlib.util
import json
import math
from itertools import pairwise
from pathlib import Path

import pytest

from hexlink.geometry import wrap_pi
from hexlink.mission.files import format_mission, load_mission, parse_mission, save_mission
from hexlink.mission.items import Mission, MissionError, MissionItem
from hexlink.navigation import mission_to_waypoints

MISSIONS_DIR = Path(__file__).resolve().parents[1] / "missions"
MAI_HOME = (55.8110, 37.5000, 180.0)

# Seed 000, Section 4, typed in again from the paper (not imported from the generator, so
# that a slip there shows here): (x north m, y east m, H up m, psi rad).
PAPER_TESTS = {
    1: [(0, 0, 0, 0), (20, 0, 20, 0)],
    2: [(0, 0, 0, 0), (0, 0, 30, 0), (100, 0, 30, 0), (120, 0, 0, 0)],
    3: [(0, 0, 30, 0), (50, 0, 30, 0), (50, 50, 30, 0)],
    4: [(0, 0, 0, 0), (80, 20, 30, 0.78), (110, 50, 33, -0.52), (40, 90, 15, -0.78),
        (90, 110, 20, 0.2), (0, 0, 0, 0)],
    5: [(0, 0, 0, 0), (0, 0, 30, -0.52), (50, 0, 30, 0), (65, 30, 35, 0.63), (50, 60, 30, 0),
        (0, 70, 20, -0.45), (0, 60, 0, 0)],
}
OWN_MISSIONS = ["climb_descent", "sharp_corners", "heading_wrap", "south_west", "east_north"]
ALL_BUNDLED = sorted(p.name for p in MISSIONS_DIR.iterdir()
                     if p.suffix in (".plan", ".waypoints"))


def _same_float(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def assert_same_mission(a: Mission, b: Mission) -> None:
    """Equal missions, NaN parameters counting as equal."""
    assert len(a.items) == len(b.items)
    assert all(_same_float(p, q) for p, q in zip(a.home, b.home))
    for left, right in zip(a.items, b.items):
        assert (left.command, left.frame, left.autocontinue) == (
            right.command, right.frame, right.autocontinue)
        for field in ("x", "y", "z", "param1", "param2", "param3", "param4"):
            assert _same_float(getattr(left, field), getattr(right, field)), (field, left, right)


def varied_mission() -> Mission:
    """Every supported command and frame, NaN defaults, odd floats, autocontinue off."""
    return Mission(
        home=(-33.45, -70.66, 570.25),
        items=(
            MissionItem(22, 3, -33.45, -70.66, 12.5, param1=0.0, param4=math.nan),
            MissionItem(178, 2, 0.0, 0.0, 0.0, param1=1.0, param2=4.5, param3=-1.0),
            MissionItem(16, 0, -33.4499, -70.6601, 601.123456789, param1=2.0, param2=0.75,
                        param4=-179.99),
            MissionItem(16, 6, -33.4498, -70.6602, 20.0, param4=1 / 3),
            MissionItem(16, 5, -33.4497, -70.6603, 590.0),
            MissionItem(19, 10, -33.4496, -70.6604, 15.0, param1=5.0, autocontinue=False),
            MissionItem(16, 1, 12.5, -7.25, -20.0),
            MissionItem(31000, 4, -7.25, 12.5, 20.0, 3.0, 10.0, -5.0, 90.0),
            MissionItem(21, 3, -33.45, -70.66, 0.0),
            MissionItem(20, 2),
        ),
    )


# --- round trips -------------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".plan", ".waypoints", ".txt"])
def test_save_then_load_gives_the_same_mission(tmp_path: Path, suffix: str) -> None:
    mission = varied_mission()
    path = tmp_path / f"m{suffix}"
    save_mission(mission, path)
    assert_same_mission(load_mission(path), mission)


def test_plan_writes_nan_as_null_and_qgc_fields(tmp_path: Path) -> None:
    path = tmp_path / "m.plan"
    save_mission(varied_mission(), path)
    doc = json.loads(path.read_text())
    assert doc["fileType"] == "Plan" and doc["version"] == 1
    assert doc["mission"]["plannedHomePosition"] == [-33.45, -70.66, 570.25]
    assert doc["mission"]["vehicleType"] == 13 and doc["mission"]["version"] == 2
    first = doc["mission"]["items"][0]
    assert first["type"] == "SimpleItem" and first["doJumpId"] == 1
    assert first["params"][3] is None  # NaN yaw
    assert "geoFence" in doc and "rallyPoints" in doc


def test_wpl_puts_home_on_line_zero_and_writes_nan() -> None:
    lines = format_mission(varied_mission(), "wpl").splitlines()
    assert lines[0] == "QGC WPL 110"
    home = lines[1].split("\t")
    assert home[:4] == ["0", "1", "0", "16"] and home[8:11] == ["-33.45", "-70.66", "570.25"]
    first = lines[2].split("\t")
    assert first[0] == "1" and first[2:4] == ["3", "22"] and first[7] == "nan"
    assert len(lines) == 2 + len(varied_mission().items)


def test_wpl_accepts_spaces_blank_lines_and_a_byte_order_mark() -> None:
    text = ("\ufeffQGC WPL 110\n0 1 0 16 0 0 0 0 55.811 37.5 180 1\n\n"
            "1  0  3  16  0 0 0 nan   55.812 37.5 30 1\n")
    mission = parse_mission(text, "spaces.waypoints")
    assert mission.home == (55.811, 37.5, 180.0)
    (item,) = mission.items
    assert (item.command, item.frame, item.x, item.z) == (16, 3, 55.812, 30.0)
    assert math.isnan(item.param4)


def test_empty_mission_round_trips(tmp_path: Path) -> None:
    for suffix in (".plan", ".waypoints"):
        path = tmp_path / f"empty{suffix}"
        save_mission(Mission(items=(), home=MAI_HOME), path)
        assert load_mission(path) == Mission(items=(), home=MAI_HOME)


# --- bundled missions --------------------------------------------------------------------


@pytest.mark.parametrize("file_name", ALL_BUNDLED)
def test_every_bundled_mission_loads_and_converts(file_name: str) -> None:
    mission = load_mission(MISSIONS_DIR / file_name)
    waypoints = mission_to_waypoints(mission)
    assert len(waypoints) == len(mission.items) >= 2


def test_make_missions_writes_the_seed000_and_own_missions() -> None:
    expected = {f"seed000_test{n}.plan" for n in PAPER_TESTS} | {
        f"{m}.plan" for m in OWN_MISSIONS} | {"seed000_test2.waypoints"}
    assert set(_load_generator().bundled_files()) == expected
    assert expected <= set(ALL_BUNDLED)
    for name in expected:  # waypoints only: the planar airframe flies them all
        mission_to_waypoints(load_mission(MISSIONS_DIR / name), attitude_items=False)


@pytest.mark.parametrize("file_name", [f"seed000_test{n}.plan" for n in PAPER_TESTS]
                         + ["seed000_test2.waypoints"])
def test_seed000_files_reproduce_the_paper(file_name: str) -> None:
    number = int(file_name.split("test")[1][0])
    mission = load_mission(MISSIONS_DIR / file_name)
    assert mission.home == MAI_HOME
    assert {(i.command, i.frame, i.param2) for i in mission.items} == {(16, 3, 0.0)}
    waypoints = mission_to_waypoints(mission)
    assert len(waypoints) == len(PAPER_TESTS[number])
    for wp, (x, y, height, psi) in zip(waypoints, PAPER_TESTS[number]):
        assert wp.position_ned_m == pytest.approx((x, y, -height), abs=1e-3)
        assert wp.yaw_rad == pytest.approx(psi, abs=1e-6)
        assert wp.acceptance_radius_m is None and wp.hold_s == 0.0


def test_seed000_waypoints_file_equals_the_plan() -> None:
    assert_same_mission(load_mission(MISSIONS_DIR / "seed000_test2.waypoints"),
                        load_mission(MISSIONS_DIR / "seed000_test2.plan"))


def _load_generator():
    spec = importlib.util.spec_from_file_location("make_missions",
                                                  MISSIONS_DIR / "make_missions.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_generator_reproduces_the_committed_files_and_is_idempotent(tmp_path: Path) -> None:
    generator = _load_generator()
    assert generator.main([str(tmp_path)]) == 0
    first = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert generator.main([str(tmp_path)]) == 0
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == first
    for name, text in first.items():
        assert (MISSIONS_DIR / name).read_bytes() == text, f"{name} is stale: run the generator"


def _polyline_ned(name: str) -> list[tuple[float, float, float]]:
    mission = load_mission(MISSIONS_DIR / f"{name}.plan")
    return [wp.position_ned_m for wp in mission_to_waypoints(mission)]


def _leg(a, b) -> float:
    return math.dist(a, b)


@pytest.mark.parametrize("name", OWN_MISSIONS)
def test_own_missions_keep_their_envelope(name: str) -> None:
    points = _polyline_ned(name)
    assert 4 <= len(points) <= 8
    assert points[0] == pytest.approx((0.0, 0.0, 0.0), abs=1e-6)  # on the ground at home
    assert all(15.0 - 1e-3 <= _leg(a, b) <= 80.0 for a, b in pairwise(points))
    assert all(5.0 - 1e-3 <= -p[2] <= 40.0 + 1e-3 for p in points[1:])


def _inside_angle_deg(a, b, c) -> float:
    """Horizontal angle at corner b between the legs to a and to c (0 = reversal)."""
    u = (a[0] - b[0], a[1] - b[1])
    v = (c[0] - b[0], c[1] - b[1])
    cos = (u[0] * v[0] + u[1] * v[1]) / (math.hypot(*u) * math.hypot(*v))
    return math.degrees(math.acos(max(-1.0, min(1.0, cos))))


def test_sharp_corners_has_acute_corners_and_a_reversal() -> None:
    points = _polyline_ned("sharp_corners")
    horizontal = [(a, b, c) for a, b, c in zip(points, points[1:], points[2:])
                  if math.hypot(a[0] - b[0], a[1] - b[1]) > 1.0]
    angles = sorted(_inside_angle_deg(a, b, c) for a, b, c in horizontal)
    assert angles[0] == pytest.approx(0.0, abs=1e-3)  # 180 deg reversal
    assert sum(30.0 - 1e-3 <= a <= 60.0 + 1e-3 for a in angles) >= 3


def test_climb_descent_has_a_vertical_leg_and_steep_slopes() -> None:
    points = _polyline_ned("climb_descent")
    slopes = [math.degrees(math.atan2(abs(b[2] - a[2]), math.hypot(b[0] - a[0], b[1] - a[1])))
              for a, b in pairwise(points)]
    assert max(slopes) == pytest.approx(90.0)
    climbs = [b[2] < a[2] for a, b in pairwise(points)]
    assert any(climbs) and not all(climbs)
    assert sum(s >= 45.0 for s in slopes) >= 4


def test_heading_wrap_crosses_plus_minus_180() -> None:
    mission = load_mission(MISSIONS_DIR / "heading_wrap.plan")
    yaws = [wp.yaw_rad for wp in mission_to_waypoints(mission)][1:]
    crossings = [a * b < 0 and abs(wrap_pi(b - a)) < math.radians(60) and abs(a) > 2.5
                 for a, b in pairwise(yaws)]
    assert sum(crossings) >= 4


@pytest.mark.parametrize(("name", "lat_sign", "lon_sign"),
                         [("south_west", -1, -1), ("east_north", 1, 1)])
def test_hemisphere_missions_are_where_they_say(name: str, lat_sign: int, lon_sign: int) -> None:
    mission = load_mission(MISSIONS_DIR / f"{name}.plan")
    assert all(math.copysign(1, i.x) == lat_sign and math.copysign(1, i.y) == lon_sign
               for i in mission.items)
    assert math.copysign(1, mission.home[0]) == lat_sign


# --- bad files: one sentence that names the file -----------------------------------------


def _plan_doc(**mission_overrides) -> dict:
    doc = json.loads(format_mission(
        Mission(items=(MissionItem(16, 3, 55.812, 37.5, 10.0, 0.0, 0.0, 0.0, 0.0),),
                home=MAI_HOME), "plan"))
    doc["mission"].update(mission_overrides)
    return doc


def _write_plan(tmp_path: Path, doc) -> Path:
    path = tmp_path / "bad.plan"
    path.write_text(json.dumps(doc))
    return path


def _item_doc(**overrides) -> dict:
    item = {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True,
            "doJumpId": 1, "params": [0, 0, 0, 0, 55.812, 37.5, 10]}
    item.update(overrides)
    return item


def _refusal(path: Path) -> str:
    with pytest.raises(MissionError) as info:
        load_mission(path)
    message = str(info.value)
    assert message.startswith(str(path))
    assert "\n" not in message and message.count(". ") == 0  # one sentence
    return message


def test_missing_file(tmp_path: Path) -> None:
    assert "does not exist" in _refusal(tmp_path / "nowhere.plan")


def test_directory_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "dir.plan"
    path.mkdir()
    assert "is a directory" in _refusal(path)


def test_binary_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "blob.plan"
    path.write_bytes(b"\xff\xfe\x00\x81binary")
    assert "not a UTF-8 text file" in _refusal(path)


def test_not_json(tmp_path: Path) -> None:
    path = tmp_path / "broken.plan"
    path.write_text('{"fileType": "Plan", ')
    assert "is not JSON" in _refusal(path)


def test_wrong_file_type(tmp_path: Path) -> None:
    doc = _plan_doc()
    doc["fileType"] = "GeoFence"
    assert "'GeoFence', not 'Plan'" in _refusal(_write_plan(tmp_path, doc))


def test_json_that_is_not_an_object(tmp_path: Path) -> None:
    assert "holds a JSON list, not a QGC plan object" in _refusal(_write_plan(tmp_path, [1, 2]))


def test_missing_planned_home(tmp_path: Path) -> None:
    doc = _plan_doc()
    del doc["mission"]["plannedHomePosition"]
    assert "no plannedHomePosition" in _refusal(_write_plan(tmp_path, doc))


@pytest.mark.parametrize(("home", "words"), [
    ([None, 37.5, 180.0], "home latitude nan"),
    ([95.0, 37.5, 180.0], "home latitude 95.0, outside -90..90"),
    ([55.8, -181.0, 180.0], "home longitude -181.0, outside -180..180"),
    ([55.8, 37.5, None], "home altitude nan"),
    ([55.8, 37.5], "expected [lat, lon, alt_amsl]"),
    ([55.8, "east", 180.0], '"east", which is not a number'),
])
def test_bad_planned_home(tmp_path: Path, home, words: str) -> None:
    assert words in _refusal(_write_plan(tmp_path, _plan_doc(plannedHomePosition=home)))


def test_missing_items_list(tmp_path: Path) -> None:
    doc = _plan_doc()
    del doc["mission"]["items"]
    assert "no 'items' list" in _refusal(_write_plan(tmp_path, doc))


@pytest.mark.parametrize(("item", "words"), [
    (_item_doc(params=[0, 0, 0, 0, 55.812, 37.5, None]), "mission item 1 has a NaN or infinite altitude"),
    (_item_doc(params=[0, 0, 0, 0, 91.0, 37.5, 10]), "mission item 1 has latitude 91.0, outside -90..90"),
    (_item_doc(params=[0, 0, 0, 0, 55.0, 190.0, 10]), "longitude 190.0, outside -180..180"),
    (_item_doc(command=12345), "command 12345, which hexlink does not fly"),
    (_item_doc(frame=7), "frame 7, which hexlink does not support"),
    ({"type": "ComplexItem", "complexItemType": "survey"}, "mission item 1 is a ComplexItem (survey)"),
    (_item_doc(type="Fence"), "type 'Fence', not 'SimpleItem'"),
    (_item_doc(params=[0, 0, 0, 55.812, 37.5, 10]), "list of 7 values"),
    (_item_doc(params=[0, "fast", 0, 0, 55.812, 37.5, 10]), 'param 2 is "fast", which is not a number'),
    (_item_doc(params=[0, True, 0, 0, 55.812, 37.5, 10]), "param 2 is true, which is not a number"),
    (_item_doc(command=16.5), "command is 16.5, which is not an integer"),
    (_item_doc(command=None), "command is missing"),
    (_item_doc(autoContinue="yes"), 'autoContinue "yes", not true/false'),
    ("waypoint", "mission item 1 is str, not a JSON object"),
])
def test_bad_plan_item(tmp_path: Path, item, words: str) -> None:
    doc = _plan_doc()
    doc["mission"]["items"].append(item)
    message = _refusal(_write_plan(tmp_path, doc))
    assert words in message


def test_infinite_parameter_is_refused(tmp_path: Path) -> None:
    doc = _plan_doc()
    doc["mission"]["items"][0]["params"][0] = math.inf  # json.dumps writes Infinity
    assert "param1 inf; parameters must be finite or NaN" in _refusal(_write_plan(tmp_path, doc))


WPL_GOOD = ("QGC WPL 110\n"
            "0\t1\t0\t16\t0\t0\t0\t0\t55.811\t37.5\t180\t1\n"
            "1\t0\t3\t16\t0\t0\t0\t0\t55.812\t37.5\t30\t1\n")


def _write_wpl(tmp_path: Path, text: str, name: str = "bad.waypoints") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_good_wpl_helper_really_loads(tmp_path: Path) -> None:
    mission = load_mission(_write_wpl(tmp_path, WPL_GOOD))
    assert mission.home == (55.811, 37.5, 180.0)
    assert len(mission.items) == 1


@pytest.mark.parametrize(("extra_line", "words"), [
    ("2\t0\t3\t16\t0\t0\t0\t0\t55.812\t37.5\t1", "line 4 has 11 columns where QGC WPL 110 needs 12"),
    ("2 0 3 16 0 0 0 0 55.812 37.5 30 1 9", "line 4 has 13 columns"),
    ("2\t0\t3\t16\t0\tfar\t0\t0\t55.812\t37.5\t30\t1", "line 4 has param2 'far', which is not a number"),
    ("2\t0\t3\t16.5\t0\t0\t0\t0\t55.812\t37.5\t30\t1", "line 4 has command '16.5', which is not an integer"),
    ("5\t0\t3\t16\t0\t0\t0\t0\t55.812\t37.5\t30\t1", "line 4 has seq 5 where 2 was expected"),
    ("2\t0\t3\t16\t0\t0\t0\t0\t55.812\t37.5\t30\t7", "line 4 has autocontinue 7, not 0 or 1"),
    ("2\t0\t3\t16\t0\t0\t0\t0\t55.812\t37.5\tnan\t1", "line 4: mission item 1 has a NaN or infinite altitude"),
    ("2\t0\t3\t16\t0\t0\t0\t0\t-90.5\t37.5\t30\t1", "line 4: mission item 1 has latitude -90.5"),
    ("2\t0\t3\t12345\t0\t0\t0\t0\t55.812\t37.5\t30\t1", "line 4: mission item 1 has command 12345"),
    ("2\t0\t3\t16\tinf\t0\t0\t0\t55.812\t37.5\t30\t1", "line 4: mission item 1 has param1 inf"),
])
def test_bad_wpl_line(tmp_path: Path, extra_line: str, words: str) -> None:
    message = _refusal(_write_wpl(tmp_path, WPL_GOOD + extra_line + "\n"))
    assert words in message


@pytest.mark.parametrize(("home_line", "words"), [
    ("0\t1\t0\t16\t0\t0\t0\t0\tnan\t37.5\t180\t1", "line 2 has home latitude nan"),
    ("0\t1\t0\t16\t0\t0\t0\t0\t55.8\t200\t180\t1", "line 2 has home longitude 200.0, outside"),
    ("0\t1\t3\t16\t0\t0\t0\t0\t55.8\t37.5\t0\t1", "home must be in frame 0"),
])
def test_bad_wpl_home(tmp_path: Path, home_line: str, words: str) -> None:
    assert words in _refusal(_write_wpl(tmp_path, f"QGC WPL 110\n{home_line}\n"))


def test_wpl_without_home_line(tmp_path: Path) -> None:
    assert "has no home line" in _refusal(_write_wpl(tmp_path, "QGC WPL 110\n\n"))


def test_wpl_other_version(tmp_path: Path) -> None:
    assert "reads only 'QGC WPL 110'" in _refusal(_write_wpl(tmp_path, "QGC WPL 120\n"))


def test_waypoints_file_without_header(tmp_path: Path) -> None:
    text = WPL_GOOD.split("\n", 1)[1]
    assert "does not start with the header line 'QGC WPL 110'" in _refusal(
        _write_wpl(tmp_path, text, "noheader.txt"))


def test_save_refuses_what_load_would_refuse(tmp_path: Path) -> None:
    bad_item = Mission(items=(MissionItem(16, 3, 55.8, 37.5, math.nan),), home=MAI_HOME)
    with pytest.raises(MissionError, match=r"nan\.plan: mission item 0 has a NaN or infinite"):
        save_mission(bad_item, tmp_path / "nan.plan")
    with pytest.raises(MissionError, match="home latitude 100.0"):
        save_mission(Mission(home=(100.0, 0.0, 0.0)), tmp_path / "home.waypoints")
    with pytest.raises(MissionError, match="extension '.json', which names no mission format"):
        save_mission(varied_mission(), tmp_path / "m.json")
    assert not any(tmp_path.iterdir())


def test_save_into_a_missing_directory(tmp_path: Path) -> None:
    with pytest.raises(MissionError, match="could not be written"):
        save_mission(varied_mission(), tmp_path / "no" / "such" / "m.plan")


# A plan as QGroundControl 4.x writes it (extra per-item altitude fields, a DO_CHANGE_SPEED
# in frame 2, RTL with zeros), trimmed to the keys that matter.
QGC_PLAN = """{
    "fileType": "Plan",
    "geoFence": {"circles": [], "polygons": [], "version": 2},
    "groundStation": "QGroundControl",
    "mission": {
        "cruiseSpeed": 15, "firmwareType": 12, "globalPlanAltitudeMode": 1, "hoverSpeed": 5,
        "items": [
            {"AMSLAltAboveTerrain": null, "Altitude": 50, "AltitudeMode": 1,
             "autoContinue": true, "command": 22, "doJumpId": 1, "frame": 3,
             "params": [0, 0, 0, null, 47.3977, 8.5456, 50], "type": "SimpleItem"},
            {"autoContinue": true, "command": 178, "doJumpId": 2, "frame": 2,
             "params": [1, 4, -1, 0, 0, 0, 0], "type": "SimpleItem"},
            {"AMSLAltAboveTerrain": null, "Altitude": 50, "AltitudeMode": 1,
             "autoContinue": true, "command": 16, "doJumpId": 3, "frame": 3,
             "params": [0, 0, 0, null, 47.3986, 8.5456, 50], "type": "SimpleItem"},
            {"autoContinue": true, "command": 20, "doJumpId": 4, "frame": 2,
             "params": [0, 0, 0, 0, 0, 0, 0], "type": "SimpleItem"}
        ],
        "plannedHomePosition": [47.3977, 8.5456, 487.9],
        "vehicleType": 2, "version": 2
    },
    "rallyPoints": {"points": [], "version": 2},
    "version": 1
}
"""


def test_loads_a_plan_as_qgroundcontrol_writes_it() -> None:
    mission = parse_mission(QGC_PLAN, "qgc.plan")
    assert mission.home == (47.3977, 8.5456, 487.9)
    assert [(i.command, i.frame) for i in mission.items] == [(22, 3), (178, 2), (16, 3), (20, 2)]
    takeoff, waypoint, home = mission_to_waypoints(mission)
    assert takeoff.position_ned_m == pytest.approx((0.0, 0.0, -50.0), abs=1e-3)
    assert takeoff.yaw_rad is None and takeoff.speed_mps is None
    # 0.0009 deg of latitude is about 100 m north at 47.4 deg.
    assert waypoint.position_ned_m == pytest.approx((100.1, 0.0, -50.0), abs=0.2)
    assert waypoint.speed_mps == 4.0 and waypoint.yaw_rad is None
    assert home.position_ned_m == (0.0, 0.0, 0.0) and home.landing


def test_the_random_missions_are_the_committed_files_and_keep_their_shape(monkeypatch) -> None:
    monkeypatch.syspath_prepend(str(MISSIONS_DIR))  # it imports make_missions, as when run
    spec = importlib.util.spec_from_file_location("make_random_missions", MISSIONS_DIR / "make_random_missions.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    files = module.random_files()
    assert len(files) == module.TRAIN_COUNT + module.TEST_COUNT
    for name, text in files.items():
        path = MISSIONS_DIR / "random" / name
        assert path.read_text(encoding="utf-8") == text, f"{path} is stale: run missions/make_random_missions.py"
        waypoints = mission_to_waypoints(load_mission(path), attitude_items=False)
        assert waypoints[0].position_ned_m == pytest.approx((0.0, 0.0, 0.0), abs=1e-3)
        airborne = [w.position_ned_m for w in waypoints[1:]]
        assert all(-40.0 - 1e-3 <= d <= 1e-3 for _, _, d in airborne)
        legs = [math.dist(a[:2], b[:2]) for a, b in pairwise(airborne)]
        assert all(15.0 - 1e-2 <= length <= 90.0 + 1e-2 or length < 1e-2 for length in legs)
    # No draw is shared between the training and the held-out missions.
    def drawn(seed):
        home, points = module.random_mission(seed)
        return home, tuple(points)

    assert {drawn(k) for k in range(module.TRAIN_COUNT)}.isdisjoint(
        drawn(module.TEST_SEED_OFFSET + k) for k in range(module.TEST_COUNT))
