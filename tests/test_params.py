"""Parameters (hexlink.params): the table, validation, the gain builders and the protocol."""

from __future__ import annotations

import dataclasses
import math

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from hexlink.airframe import OmniHexParams
from hexlink.control.backstepping import LocomotionGains
from hexlink.control.lyapunov import LyapunovGains
from hexlink.control.path import PathGains
from hexlink.control.trajectory import LelkovGains
from hexlink.controllers import make_controller, with_params
from hexlink.params import PARAM_SPECS, ParamChanged, ParamRefused, Params, float32

REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32
GAINS = {"locomotion": LocomotionGains, "lelkov": LelkovGains, "path": PathGains, "lyapunov": LyapunovGains}

_tx = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
_rx = mavlink2.MAVLink(None)
_vehicle_tx = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)


def wire(msg):
    return _rx.parse_char(msg.pack(_tx))


def send(params: Params, msg) -> list:
    return [_rx.parse_char(m.pack(_vehicle_tx)) for m in params.handle(wire(msg))]


def param_set(name: str, value: float, target=(1, 1)):
    return mavlink2.MAVLink_param_set_message(*target, name.encode(), value, REAL32)


def test_every_gain_field_has_a_parameter_and_every_parameter_a_field():
    # Catches drift when someone adds, renames or removes a gain.
    for group, cls in GAINS.items():
        fields = {f.name for f in dataclasses.fields(cls)}
        mapped = {s.field for s in PARAM_SPECS if s.group == group}
        assert mapped == fields, (group, fields ^ mapped)


def test_names_are_unique_and_fit_param_id():
    names = [s.name for s in PARAM_SPECS]
    assert len(names) == len(set(names))
    assert all(len(n) <= 16 and n.isupper() for n in names)


def test_defaults_build_the_default_gains_and_lie_in_range():
    params = Params()
    built = {"locomotion": params.locomotion_gains(), "lelkov": params.lelkov_gains(),
             "path": params.path_gains(), "lyapunov": params.lyapunov_gains()}
    for group, cls in GAINS.items():
        for field in dataclasses.fields(cls):
            default, value = getattr(cls(), field.name), getattr(built[group], field.name)
            assert value == (default if default is None else pytest.approx(default)), field.name
    for spec in PARAM_SPECS:
        assert spec.minimum <= spec.default <= spec.maximum, spec.name


def test_setting_a_gain_bumps_the_version_and_reaches_the_builder():
    params = Params()
    assert params.set("LOC_K2", 3.0) is None
    assert params.version == 1 and params.locomotion_gains().k2 == 3.0
    assert params.set("LOC_K2", 3.0) is None and params.version == 1  # no change
    assert params.set("LOC_TILT_MAX", 30.0) is None
    assert params.locomotion_gains().max_tilt_rad == pytest.approx(math.radians(30.0))
    assert params.set("LOC_RATE_TAU", 0.05) is None
    assert params.locomotion_gains().desired_rate_tau_s == 0.05
    assert params.set("LOC_RATE_TAU", 0.0) is None
    assert params.locomotion_gains().desired_rate_tau_s is None
    assert params.set("PATH_YAWR_MAX", 90.0) is None
    assert params.path_gains().max_yaw_rate_radps == pytest.approx(math.pi / 2)
    assert params.set("LEL_KPX", 1.0) is None and params.lelkov_gains().kpx == 1.0
    assert params.pop_events()[0] == ParamChanged("LOC_K2", 3.0)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, -1.0, 1e6])
def test_bad_values_are_refused_and_change_nothing(value):
    params = Params()
    reason = params.set("LOC_K2", value)
    assert reason is not None and "LOC_K2" in reason
    assert params.get("LOC_K2") == 2.4 and params.version == 0
    assert params.pop_events() == [ParamRefused("LOC_K2", reason)]


def test_whole_number_parameters_refuse_fractions():
    params = Params()
    assert params.set("NAV_DLL_ACT", 1.5) is not None
    assert params.set("NAV_DLL_ACT", 2.0) is None
    assert params.link_loss_action == "return"


def test_link_loss_action_by_word():
    params = Params()
    params.set_link_loss_action("land")
    assert params.get("NAV_DLL_ACT") == 3.0
    with pytest.raises(ValueError, match="link loss action"):
        params.set_link_loss_action("panic")


def test_overrides_and_their_validation():
    params = Params({"PATH_CRUISE": 2.0, "MIS_TAKEOFF_ALT": 10.0})
    assert params.path_gains().cruise_speed_mps == 2.0 and params.takeoff_altitude_m == 10.0
    assert params.version == 0 and params.events == []
    with pytest.raises(ValueError, match="no parameter"):
        Params({"NOPE": 1.0})
    with pytest.raises(ValueError, match="range"):
        Params({"PATH_CRUISE": 0.0})


def test_mission_setting_accessors():
    params = Params()
    assert params.acceptance_radius_m == 0.5
    assert params.takeoff_altitude_m == 5.0
    assert params.return_altitude_m == 5.0
    assert params.land_speed_mps == 1.0
    assert params.link_loss_action == "continue"
    assert params.link_loss_timeout_s == 10.0
    assert params.disarm_after_landing_s == 2.0


def test_request_list_sends_every_parameter_once_with_count_and_index():
    params = Params()
    values = send(params, mavlink2.MAVLink_param_request_list_message(1, 1))
    assert [v.param_index for v in values] == list(range(len(PARAM_SPECS)))
    assert {v.param_count for v in values} == {len(PARAM_SPECS)}
    assert {v.param_type for v in values} == {REAL32}
    assert [v.param_id for v in values] == list(params.names)


def test_request_read_by_name_and_by_index():
    params = Params()
    by_name = send(params, mavlink2.MAVLink_param_request_read_message(1, 1, b"LOC_K6", -1))
    assert (by_name[0].param_id, by_name[0].param_value) == ("LOC_K6", pytest.approx(4.65))
    index = params.names.index("NAV_ACC_RAD")
    by_index = send(params, mavlink2.MAVLink_param_request_read_message(1, 1, b"", index))
    assert by_index[0].param_id == "NAV_ACC_RAD" and by_index[0].param_index == index
    assert send(params, mavlink2.MAVLink_param_request_read_message(1, 1, b"NOPE", -1)) == []
    assert send(params, mavlink2.MAVLink_param_request_read_message(1, 1, b"", 999)) == []


def test_param_set_answers_with_the_value_in_force():
    params = Params()
    accepted = send(params, param_set("PATH_CRUISE", 2.5))
    assert accepted[0].param_value == 2.5 and params.path_gains().cruise_speed_mps == 2.5
    refused = send(params, param_set("PATH_CRUISE", math.nan))
    assert refused[0].param_value == 2.5
    refused = send(params, param_set("PATH_CRUISE", 100.0))
    assert refused[0].param_value == 2.5
    assert send(params, param_set("NOPE", 1.0)) == []


def test_a_sixteen_character_name_works():
    long = next(s.name for s in PARAM_SPECS if len(s.name) == max(len(p.name) for p in PARAM_SPECS))
    params = Params()
    value = send(params, mavlink2.MAVLink_param_request_read_message(1, 1, long.encode(), -1))
    assert value[0].param_id == long


def test_a_float32_value_reads_back_exactly():
    params = Params()
    value = send(params, param_set("LOC_K2", 2.7))[0]
    assert params.get("LOC_K2") == float32(2.7) == value.param_value


def test_messages_for_another_component_are_ignored():
    params = Params()
    assert send(params, param_set("LOC_K2", 3.0, target=(1, 2))) == []
    assert send(params, mavlink2.MAVLink_param_request_list_message(2, 1)) == []
    assert len(send(params, mavlink2.MAVLink_param_request_list_message(1, 0))) == len(PARAM_SPECS)


def test_omni_gains_are_one_parameter_per_axis_and_reach_the_controller():
    params = Params()
    assert params.lyapunov_gains() == LyapunovGains()  # exactly, sqrt(3) included
    assert params.set("LYA_K1_POS_D", 4.0) is None and params.set("LYA_K2_RATE_Y", 3.0) is None
    gains = params.lyapunov_gains()
    assert gains.position_stiffness == (1.0, 1.0, 4.0) and gains.rate_damping == (2.0, 3.0, 2.0)
    assert "LYA_K1_POS_D" in params.set("LYA_K1_POS_D", 0.0)  # out of range: refused, kept
    from hexlink.flight_plan import Waypoint

    airframe = OmniHexParams()
    controller = make_controller(airframe, "lyapunov-di", (0.0, 0.0, 0.0), [Waypoint((0.0, 0.0, -5.0))], 0.004)
    assert controller.gains == LyapunovGains()
    rebuilt = with_params(controller, params)
    assert rebuilt.gains == gains and rebuilt.route == controller.route


def test_a_vehicle_serves_its_own_airframes_gains_and_the_mission_settings():
    for kind, mine, other in (("planar-hex", "LOC_K2", "LYA_K1_ATT"), ("omni-hex", "LYA_K1_ATT", "PATH_CRUISE")):
        params = Params(airframe_kind=kind)
        assert mine in params.names and "NAV_ACC_RAD" in params.names and other not in params.names
        values = send(params, mavlink2.MAVLink_param_request_list_message(1, 1))
        assert {v.param_count for v in values} == {len(params.names)} and len(values) == len(params.names)
        assert send(params, param_set(other, 1.0)) == []  # unknown here: no answer, as the protocol says
        assert params.pop_events()[-1] == ParamRefused(other, f"there is no parameter {other!r}")
    with pytest.raises(ValueError, match="unknown airframe kind"):
        Params(airframe_kind="quadcopter")
