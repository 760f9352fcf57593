"""Mission files (hexlink.mission.files): whatever a .plan or a QGC WPL file holds, loading
it is a Mission or one sentence naming the file and the place, never a traceback or a hang;
what loads flies (hexsim run ends).

Found before: a .plan of 100,000 nested ``[`` was a RecursionError; a 5000-digit integer
a ValueError; a hold of 10^15 s a hexsim run that never ended; an acceptance radius of
1e300 m an OverflowError in the omni controller; a home 1e300 m high a struct.error in the
plant.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from input_checks import deadline, outcome, refusal

import sim.cli
from hexlink.mission.feasibility import check_mission
from hexlink.mission.files import MAX_FILE_BYTES, MAX_ITEMS, load_mission
from hexlink.mission.items import MissionError
from hexlink.params import Params

MISSIONS = Path(__file__).resolve().parent.parent / "missions"
PLAN = json.loads((MISSIONS / "seed000_test1.plan").read_text())
WPL = (MISSIONS / "seed000_test2.waypoints").read_text()

nasty_numbers = st.one_of(
    st.sampled_from([0, -1, 0.0, -0.0, -1.0, 1e300, -1e300, 1e-300, 3e38, 1e15, 10**30,
                     2**63, -(2**63), 3600.0, 3600.5, 90.0, 180.0, 360.0, 361.0, 1e5, 1.5e5]),
    st.floats(allow_nan=False, allow_infinity=False),
)
json_scalars = st.one_of(st.none(), st.booleans(), nasty_numbers, st.text(max_size=40))
json_values = st.recursive(json_scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=12)


def _paths(node, prefix=()):
    """Every place in a JSON document, as a tuple of keys and indices."""
    yield prefix
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, (*prefix, key))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            yield from _paths(value, (*prefix, index))


PLACES = [p for p in _paths(PLAN) if p]


def _replaced(doc, place, value):
    doc = copy.deepcopy(doc)
    node = doc
    for key in place[:-1]:
        node = node[key]
    node[place[-1]] = value
    return doc


def _check_loads_or_one_sentence(path: Path) -> bool:
    """True if it loaded; otherwise the refusal is one sentence naming the file."""
    try:
        with deadline(10.0, f"load_mission({path.name})"):
            load_mission(path)
    except MissionError as exc:
        message = str(exc)
        assert message.startswith(str(path)), message
        assert "\n" not in message and len(message) < 400, message
        return False
    return True


def _flies(path: Path, airframe: str) -> None:
    """hexsim run ends (completed, stuck, timeout or diverged), without a traceback: 20 s
    of sim time at most (an endless hold is the loader's to refuse, tested apart), within
    a minute of wall time whatever the load of the machine."""
    status, _, err = outcome(sim.cli.main, ["run", str(path), "--airframe", airframe, "--json",
                                            "--max-time", "20"], seconds=60.0)
    assert status in (0, 1, 2), err
    assert "Traceback" not in err, err
    if status == 2:  # refused by the flight (an attitude item on the planar airframe, ...)
        assert err.strip().startswith("hexsim: error: ") and "\n" not in err.strip(), err


@settings(max_examples=150, deadline=None)
@given(place=st.sampled_from(PLACES), value=json_values)
def test_any_value_at_any_place_of_a_plan_loads_or_is_one_sentence(tmp_path_factory, place, value):
    path = tmp_path_factory.mktemp("plan") / "m.plan"
    path.write_text(json.dumps(_replaced(PLAN, place, value)))
    _check_loads_or_one_sentence(path)


# The numbers of each item, by the commands that give them a meaning.
COMMANDS = [16, 19, 20, 21, 22, 178, 31000]
FRAMES = [0, 1, 3, 4, 6, 10]
item_numbers = st.one_of(st.none(), nasty_numbers,
                         st.sampled_from([0.0, 1.0, 5.0, -1.0, -2.0, 45.0, 20.0]))


@st.composite
def random_item(draw):
    command = draw(st.sampled_from(COMMANDS))
    frame = draw(st.sampled_from(FRAMES))
    params = [draw(item_numbers) for _ in range(4)]
    if frame in (0, 3, 6, 10):  # near home by default, anything on request
        position = [draw(st.one_of(st.just(55.8111 + 1e-4 * k), item_numbers)) if k < 2
                    else draw(st.one_of(st.just(5.0), item_numbers)) for k in range(3)]
        if position[0] is not None and not isinstance(position[0], float):
            position[0] = float(position[0])
        position[1] = 37.5 if position[1] == 55.8112 else position[1]
    else:
        position = [draw(st.one_of(st.sampled_from([3.0, -4.0, 0.0]), item_numbers)) for _ in range(3)]
    return {"autoContinue": True, "command": command, "doJumpId": 1, "frame": frame,
            "params": [*params, *position], "type": "SimpleItem"}


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(items=st.lists(random_item(), min_size=1, max_size=3),
       airframe=st.sampled_from(["planar-hex", "omni-hex"]))
def test_items_of_nasty_numbers_are_refused_in_one_sentence_or_fly(tmp_path_factory, items, airframe):
    doc = copy.deepcopy(PLAN)
    doc["mission"]["items"] = items
    path = tmp_path_factory.mktemp("plan") / "m.plan"
    path.write_text(json.dumps(doc))
    loaded = _check_loads_or_one_sentence(path)
    event("loaded and flown" if loaded else "refused")
    if loaded:
        _flies(path, airframe)


# A file's items are judged as an upload's (hexlink.mission.validate): the same sentence
# for the same number whichever way it reaches the vehicle. (A negative hold or radius
# means "the default", as navigation flies it, and is not refused.)
@pytest.mark.parametrize(("params", "place"), [
    ([1e15, 0, 0, None], "holds 1e+15 s, longer than 3600 s (param 1)"),
    ([0, 1e300, 0, None], "has acceptance radius 1e+300 m, larger than 50 m (param 2)"),
    ([0, 0, 0, 1e30], "has heading 1e+30 degrees, outside -360..360 (param 4)"),
])
def test_the_nasty_number_is_named(tmp_path, params, place):
    doc = copy.deepcopy(PLAN)
    doc["mission"]["items"][1]["params"][:4] = params
    path = tmp_path / "m.plan"
    path.write_text(json.dumps(doc))
    with pytest.raises(MissionError) as caught:
        load_mission(path)
    assert f"mission item 1 {place}" in str(caught.value)


def test_far_and_high_positions_and_homes_are_named(tmp_path):
    # How far and how high is the feasibility check's, with the vehicle's parameters; the
    # file itself only bounds its home.
    cases = [
        ((1, [0, 0, 0, None, 2e5, 0.0, -5.0]), "200.0 km from item 0, farther than MIS_DIST_WPS"),
        ((1, [0, 0, 0, None, 3.0, 0.0, -2e4]), "20000 m above home"),
        ((3, [0, 0, 0, None, 55.9, 37.5, 2e4]), "20000 m above home"),
        ((0, [0, 0, 0, None, 55.9, 37.5, -2000.0]), "below home"),
    ]
    limits = Params(airframe_kind="planar-hex").feasibility_limits()
    for (frame, params), expected in cases:
        doc = copy.deepcopy(PLAN)
        doc["mission"]["items"][1].update(frame=frame, params=params)
        path = tmp_path / "m.plan"
        path.write_text(json.dumps(doc))
        mission = load_mission(path)
        problem = check_mission(mission.items, mission.home, limits)
        assert problem is not None and expected in problem.message, (expected, problem)
    doc = copy.deepcopy(PLAN)
    doc["mission"]["plannedHomePosition"][2] = 1e300
    path.write_text(json.dumps(doc))
    with pytest.raises(MissionError, match=r"home altitude 1e\+300 m, outside -1000\.\.10000 m"):
        load_mission(path)
    doc["mission"]["items"][1]["command"] = 178
    doc["mission"]["items"][1]["params"][1] = 1e30
    doc["mission"]["plannedHomePosition"][2] = 180.0
    path.write_text(json.dumps(doc))
    with pytest.raises(MissionError, match=r"changes the speed to 1e\+30 m/s"):
        load_mission(path)


def test_a_hundred_thousand_nested_brackets_are_one_sentence_fast(tmp_path):
    for text in ("[" * 100_000, '{"a":' * 100_000, "[" * 100_000 + "]" * 100_000):
        path = tmp_path / "deep.plan"
        path.write_text(text)
        with pytest.raises(MissionError) as caught, deadline(5.0, "load_mission"):
            load_mission(path)
        assert str(caught.value) == (f"{path} nests JSON arrays and objects more than 64 deep, "
                                     "which no QGC plan does")
    # Brackets inside strings are no nesting.
    doc = copy.deepcopy(PLAN)
    doc["groundStation"] = "[" * 1000
    path.write_text(json.dumps(doc))
    assert load_mission(path).items


def test_the_deep_plan_is_one_sentence_from_hexsim_run(tmp_path):
    path = tmp_path / "deep.plan"
    path.write_text("[" * 100_000)
    line = refusal(sim.cli.main, "hexsim", ["run", str(path)])
    assert "more than 64 deep" in line


def test_huge_files_and_numbers_are_bounded(tmp_path):
    huge = tmp_path / "huge.plan"
    with huge.open("wb") as file:
        file.truncate(1 << 32)  # sparse 4 GiB
    with pytest.raises(MissionError, match="larger than 8 MiB"), deadline(5.0, "load_mission"):
        load_mission(huge)
    with pytest.raises(MissionError, match="larger than 8 MiB"), deadline(5.0, "load_mission"):
        load_mission("/dev/zero")  # endless: only MAX_FILE_BYTES + 1 are read
    digits = tmp_path / "digits.plan"
    digits.write_text(json.dumps(PLAN).replace('"version": 1', '"version": ' + "9" * 5000))
    with pytest.raises(MissionError, match="thousands of digits"):
        load_mission(digits)
    many = copy.deepcopy(PLAN)
    many["mission"]["items"] = [PLAN["mission"]["items"][1]] * (MAX_ITEMS + 1)
    path = tmp_path / "many.plan"
    path.write_text(json.dumps(many))
    assert path.stat().st_size < MAX_FILE_BYTES
    with pytest.raises(MissionError, match=f"holds {MAX_ITEMS + 1} mission items"):
        load_mission(path)
    long_value = copy.deepcopy(PLAN)
    long_value["mission"]["items"][0]["params"][0] = "x" * 100_000
    path.write_text(json.dumps(long_value))
    with pytest.raises(MissionError) as caught:
        load_mission(path)
    assert len(str(caught.value)) < 300  # the value is shown short


# --- QGC WPL ---------------------------------------------------------------------------------

WPL_LINES = WPL.splitlines()
wpl_tokens = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "1e400", "1e300", "-1", "0", "1", "3.5", "", "x",
                     "1_0", "0x10", "9" * 400, "NaN", "16", "3", "1e15"]),
    st.floats().map(repr),
)


@st.composite
def wpl_text(draw):
    lines = list(WPL_LINES)
    for _ in range(draw(st.integers(1, 4))):
        row = draw(st.integers(1, len(lines) - 1))
        fields = lines[row].split("\t")
        action = draw(st.sampled_from(["replace", "replace", "drop", "add", "garbage"]))
        if action == "replace":
            fields[draw(st.integers(0, len(fields) - 1))] = draw(wpl_tokens)
        elif action == "drop":
            fields.pop(draw(st.integers(0, len(fields) - 1)))
        elif action == "add":
            fields.append(draw(wpl_tokens))
        else:
            fields = [draw(st.text(max_size=30))]
        lines[row] = "\t".join(fields)
    return "\n".join(lines) + "\n"


@settings(max_examples=150, deadline=None)
@given(text=wpl_text())
def test_any_wpl_line_loads_or_is_one_sentence_naming_the_line(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("wpl") / "m.waypoints"
    path.write_text(text)
    try:
        with deadline(10.0, "load_mission"):
            load_mission(path)
    except MissionError as exc:
        message = str(exc)
        assert message.startswith(str(path)) and "\n" not in message and len(message) < 400
        assert " line " in message or "home" in message or "holds" in message, message


def test_every_bundled_mission_still_loads():
    for path in sorted(MISSIONS.glob("*.plan")) + sorted(MISSIONS.glob("*.waypoints")):
        mission = load_mission(path)
        assert mission.items and all(math.isfinite(v) for v in mission.home), path
