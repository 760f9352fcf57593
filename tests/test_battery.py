"""The battery: the plant's model (sim/battery.py), BATTERY_STATUS both ways
(hexlink/battery_link.py), the vehicle's monitor and failsafe (hexlink/vehicle/battery_monitor.py),
and the pair over real UDP with a pymavlink peer."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2
from sitl_helpers import Probe, Process, free_udp_port, hexlink_command

from hexlink.airframe import load_airframe
from hexlink.battery_link import (
    BATTERY_STATUS_LAYOUT,
    BatteryReading,
    battery_status,
    read_battery_status,
)
from hexlink.companion.core import make_vehicle
from hexlink.state import VehicleState
from hexlink.vehicle import Mode
from hexlink.vehicle.battery_monitor import BatteryLevel, BatteryMonitor, action_mode, level_of
from sim.battery import (
    DEFAULT_BATTERIES,
    Battery,
    BatterySpec,
    battery_current_a,
    cell_open_circuit_v,
    electrical_power_w,
    rotor_power_w,
)

PX4_THRESHOLDS = (0.15, 0.07, 0.05)


# --- the model --------------------------------------------------------------------------


def test_open_circuit_voltage_is_chen_and_rincon_moras_fit():
    assert cell_open_circuit_v(1.0) == pytest.approx(4.1029, abs=1e-4)
    assert cell_open_circuit_v(0.5) == pytest.approx(3.8034, abs=1e-3)
    assert cell_open_circuit_v(0.0) == pytest.approx(2.654, abs=1e-3)
    values = [cell_open_circuit_v(k / 100) for k in range(101)]
    assert all(b > a for a, b in itertools.pairwise(values)), "not increasing with the charge"
    assert cell_open_circuit_v(-1.0) == cell_open_circuit_v(0.0)
    assert cell_open_circuit_v(math.nan) == cell_open_circuit_v(0.0)


def test_rotor_power_is_momentum_theory_over_the_figure_of_merit():
    spec = DEFAULT_BATTERIES["planar-hex"]
    area = math.pi * 0.1905**2
    ideal = 9.81**1.5 / math.sqrt(2 * 1.225 * area)
    assert rotor_power_w(9.81, spec) == pytest.approx(ideal / 0.6)
    assert rotor_power_w(-9.81, spec) == rotor_power_w(9.81, spec)  # reversed rotors count |T|
    assert rotor_power_w(math.nan, spec) == 0.0
    # Hover of the 6 kg planar airframe: 6 x 9.81 N.
    assert electrical_power_w([9.81] * 6, spec) == pytest.approx(6 * ideal / 0.6 / 0.8 + 10.0)


@given(st.floats(0.0, 5000.0), st.floats(1.0, 60.0), st.floats(0.001, 1.0))
def test_current_delivers_the_power_through_the_resistance(power, ocv, resistance):
    current = battery_current_a(power, ocv, resistance)
    limit = ocv * ocv / (4 * resistance)
    if power < limit * 0.999:
        assert (ocv - current * resistance) * current == pytest.approx(power, rel=1e-6, abs=1e-6)
    else:
        assert current == pytest.approx(ocv / (2 * resistance))  # the largest-power current


def test_hover_drains_the_planar_pack_as_the_datasheets_say():
    battery = Battery(DEFAULT_BATTERIES["planar-hex"])
    for _ in range(15_000):  # 60 s at the plant's 4 ms
        battery.advance([9.81] * 6, 0.004)
    reading = battery.reading()
    assert 28.0 < reading.current_a < 34.0
    assert reading.voltage_v < 6 * cell_open_circuit_v(battery.soc)  # sagging under load
    assert reading.voltage_v == pytest.approx(6 * cell_open_circuit_v(battery.soc) - reading.current_a * 0.018)
    assert reading.consumed_mah == pytest.approx(reading.current_a * 60 / 3.6, rel=0.01)
    assert 15 * 60 < reading.time_remaining_s < 22 * 60  # a 10 Ah pack hovers some 19 minutes
    assert reading.remaining == pytest.approx(1.0 - reading.consumed_mah / 10_000.0)


def test_start_charge_and_capacity_options():
    spec = DEFAULT_BATTERIES["omni-hex"].with_options(capacity_ah=1.0, start_soc=0.5)
    battery = Battery(spec)
    assert battery.reading().remaining == 0.5
    assert battery.reading().voltage_v == pytest.approx(3 * cell_open_circuit_v(0.5))
    with pytest.raises(ValueError):
        BatterySpec(cells=0, capacity_ah=1.0, cell_resistance_ohm=0.01, rotor_radius_m=0.1)


# --- BATTERY_STATUS both ways -------------------------------------------------------------


def _wire(msg) -> tuple:
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    return BATTERY_STATUS_LAYOUT.unpack(msg.pack(mav))


def test_battery_status_round_trip():
    reading = BatteryReading(22.2, 6, 31.25, 812.0, 64_000.0, 0.42, 605.0)
    msg = battery_status(reading, mavlink2.MAV_BATTERY_CHARGE_STATE_OK)
    assert list(msg.voltages[:6]) == [3700] * 6 and msg.voltages[6] == 0xFFFF
    assert (msg.current_battery, msg.current_consumed, msg.energy_consumed) == (3125, 812, 640)
    assert (msg.battery_remaining, msg.time_remaining, msg.type) == (42, 605, mavlink2.MAV_BATTERY_TYPE_LIPO)
    back = read_battery_status(_wire(msg))
    assert back == pytest.approx(reading, rel=1e-3)


def test_fourteen_cells_use_voltages_ext():
    msg = battery_status(BatteryReading(14 * 3.8, 14, 1.0, 0.0, 0.0, 0.9, math.inf))
    assert list(msg.voltages_ext) == [3800] * 4
    back = read_battery_status(_wire(msg))
    assert back is not None and back.cells == 14 and back.voltage_v == pytest.approx(14 * 3.8)
    assert back.time_remaining_s == math.inf


_ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=300)
@given(_ANY_FLOAT, st.integers(-5, 40), _ANY_FLOAT, _ANY_FLOAT, _ANY_FLOAT, _ANY_FLOAT, _ANY_FLOAT)
def test_packing_and_reading_any_reading_never_raises(voltage, cells, current, mah, joules, remaining, left):
    msg = battery_status(BatteryReading(voltage, cells, current, mah, joules, remaining, left))
    back = read_battery_status(_wire(msg))
    if back is not None:
        assert back.voltage_v > 0.0 and 1 <= back.cells <= 14


@settings(max_examples=300)
@given(st.binary(min_size=0, max_size=BATTERY_STATUS_LAYOUT.size))
def test_reading_any_payload_never_raises(payload):
    values = BATTERY_STATUS_LAYOUT.struct.unpack(payload.ljust(BATTERY_STATUS_LAYOUT.size, b"\0"))
    back = read_battery_status(values)
    assert back is None or back.voltage_v > 0.0


# --- the monitor --------------------------------------------------------------------------


def _reading(remaining: float) -> BatteryReading:
    return BatteryReading(22.0, 6, 30.0, 0.0, 0.0, remaining, 600.0)


def test_levels_and_actions_are_px4s():
    assert level_of(0.16, *PX4_THRESHOLDS) is BatteryLevel.NONE
    assert level_of(0.14, *PX4_THRESHOLDS) is BatteryLevel.LOW
    assert level_of(0.06, *PX4_THRESHOLDS) is BatteryLevel.CRITICAL
    assert level_of(0.04, *PX4_THRESHOLDS) is BatteryLevel.EMERGENCY
    assert level_of(math.nan, *PX4_THRESHOLDS) is BatteryLevel.NONE
    assert [action_mode(a, BatteryLevel.CRITICAL) for a in range(4)] == [None, Mode.RTL, Mode.LAND, Mode.RTL]
    assert [action_mode(a, BatteryLevel.EMERGENCY) for a in range(4)] == [None, Mode.RTL, Mode.LAND, Mode.LAND]
    assert all(action_mode(a, BatteryLevel.LOW) is None for a in range(4))


def _check(monitor: BatteryMonitor, remaining: float, t: float, mode: str = Mode.MISSION, armed: bool = True,
           action: int = 3):
    monitor.take(_reading(remaining), t)
    return monitor.check(t, thresholds=PX4_THRESHOLDS, action=action, armed=armed, in_flight=armed, mode=mode)


def test_monitor_warns_returns_then_lands_once_each():
    monitor = BatteryMonitor()
    assert _check(monitor, 0.5, 0.0) is None
    low = _check(monitor, 0.14, 1.0)
    assert low is not None and low.mode is None and low.severity == mavlink2.MAV_SEVERITY_WARNING
    assert low.text == "Low battery: 14% left, return advised"
    assert _check(monitor, 0.16, 2.0) is None  # recovering under load does not clear it
    assert _check(monitor, 0.13, 3.0) is None  # said once
    critical = _check(monitor, 0.06, 4.0)
    assert critical is not None and critical.mode == Mode.RTL and "returning" in critical.text
    assert _check(monitor, 0.055, 5.0, mode=Mode.RTL) is None
    emergency = _check(monitor, 0.04, 6.0, mode=Mode.RTL)
    assert emergency is not None and emergency.mode == Mode.LAND
    assert emergency.severity == mavlink2.MAV_SEVERITY_EMERGENCY
    assert monitor.arming_problem() == "battery emergency (4% left)"


def test_monitor_never_turns_a_landing_into_a_return():
    monitor = BatteryMonitor()
    _check(monitor, 0.5, 0.0, mode=Mode.LAND)
    response = _check(monitor, 0.06, 1.0, mode=Mode.LAND)
    assert response is not None and response.mode is None and "landing" in response.text


def test_monitor_only_warns_of_the_level_it_armed_at_and_forgets_stale_readings():
    monitor = BatteryMonitor()
    assert _check(monitor, 0.06, 0.0, armed=False) is None
    assert monitor.level is BatteryLevel.CRITICAL
    response = _check(monitor, 0.06, 1.0)  # armed (forced) at critical
    assert response is not None and response.mode is None
    assert monitor.reading(1.0 + 4.9) is not None and monitor.reading(1.0 + 5.1) is None


@settings(max_examples=300)
@given(st.lists(st.tuples(_ANY_FLOAT, st.floats(-10, 100), st.integers(-3, 7), st.booleans()), max_size=30))
def test_monitor_never_raises(events):
    monitor = BatteryMonitor()
    for remaining, t, action, armed in events:
        monitor.take(_reading(remaining), t)
        monitor.check(t, thresholds=PX4_THRESHOLDS, action=action, armed=armed, in_flight=armed, mode=Mode.MISSION)
        monitor.arming_problem()


# --- the vehicle ----------------------------------------------------------------------------


def _hover_state(t: float, down_m: float = -10.0) -> VehicleState:
    return VehicleState(t, (0.0, 0.0, down_m), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def _texts(msgs) -> list[str]:
    return [m.text for m in msgs if m.get_type() == "STATUSTEXT"]


def test_vehicle_reports_the_battery_and_returns_then_lands():
    vehicle = make_vehicle(load_airframe("planar-hex"))
    sys_status = vehicle._reporter.build(mavlink2.MAVLINK_MSG_ID_SYS_STATUS)
    assert (sys_status.voltage_battery, sys_status.current_battery, sys_status.battery_remaining) == (0xFFFF, -1, -1)
    assert vehicle._reporter.build(mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS) is None  # not measured
    vehicle.observe(_hover_state(0.0, 0.0), [0.0] * 6, None, 0.0)
    assert vehicle.arm(0.1) is None and vehicle.takeoff(0.1, 10.0) is None
    vehicle.observe(_hover_state(1.0), [9.81] * 6, None, 1.0)
    vehicle.observe_battery(_reading(0.5), 1.0)
    sys_status = vehicle._reporter.build(mavlink2.MAVLINK_MSG_ID_SYS_STATUS)
    assert (sys_status.voltage_battery, sys_status.current_battery, sys_status.battery_remaining) == (22000, 3000, 50)
    assert sys_status.onboard_control_sensors_health & mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY
    status = vehicle._reporter.build(mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS)
    assert status.battery_remaining == 50 and status.charge_state == mavlink2.MAV_BATTERY_CHARGE_STATE_OK
    out = vehicle.observe_battery(_reading(0.06), 2.0)
    assert vehicle.mode == Mode.RTL and "Critical battery: 6% left, returning" in _texts(out)
    out = vehicle.observe_battery(_reading(0.04), 3.0)
    assert vehicle.mode == Mode.LAND and "Emergency battery: 4% left, landing" in _texts(out)
    status = vehicle._reporter.build(mavlink2.MAVLINK_MSG_ID_SYS_STATUS)
    assert not status.onboard_control_sensors_health & mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY
    # Stale: not measured again.
    vehicle.observe(_hover_state(9.0), [9.81] * 6, None, 9.0)
    assert vehicle._reporter.build(mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS) is None


def test_vehicle_refuses_to_arm_on_a_critical_battery_unless_forced():
    vehicle = make_vehicle(load_airframe("planar-hex"))
    vehicle.observe(_hover_state(0.0, 0.0), [0.0] * 6, None, 0.0)
    vehicle.observe_battery(_reading(0.06), 0.0)
    assert vehicle.arm(0.1) == "Arming refused: battery critical (6% left)"
    vehicle.params.set("COM_LOW_BAT_ACT", 0)
    assert vehicle.arming_problem() == "battery critical (6% left)"


# --- the pair over UDP ------------------------------------------------------------------------


def test_pair_streams_battery_status_and_sys_status_to_a_pymavlink_peer():
    port = free_udp_port()
    with Process(hexlink_command("sitl", "--lockstep", "--gcs-port", str(port), "--battery-soc", "0.5",
                                 "--battery-capacity", "4")) as sitl:
        sitl.wait_line(r"ground stations on", 30.0)
        with Probe(("127.0.0.1", port)) as probe:
            status = probe.wait_for(lambda m: m.get_type() == "BATTERY_STATUS", 20.0, "BATTERY_STATUS")
            assert status.get_srcSystem() == 1 and status.get_srcComponent() == 1
            assert list(status.voltages[:6]) != [0xFFFF] * 6 and status.voltages[6] == 0xFFFF
            assert 49 <= status.battery_remaining <= 50
            assert status.current_battery > 0  # avionics, on the ground
            sys_status = probe.wait_for(lambda m: m.get_type() == "SYS_STATUS" and m.battery_remaining >= 0,
                                        10.0, "SYS_STATUS with the battery")
            assert sys_status.voltage_battery == pytest.approx(sum(status.voltages[:6]), abs=60)


def test_pair_without_a_battery_says_not_measured():
    port = free_udp_port()
    with Process(hexlink_command("sitl", "--lockstep", "--gcs-port", str(port), "--no-battery")) as sitl:
        sitl.wait_line(r"ground stations on", 30.0)
        with Probe(("127.0.0.1", port)) as probe:
            first = probe.wait_for(lambda m: m.get_type() == "SYS_STATUS", 20.0, "SYS_STATUS")
            assert (first.voltage_battery, first.battery_remaining) == (0xFFFF, -1)
            # Three more: a BATTERY_STATUS would have come by then (0.5 Hz).
            for _ in range(3):
                msg = probe.wait_for(lambda m: m.get_type() in ("SYS_STATUS", "BATTERY_STATUS"), 10.0, "SYS_STATUS")
                assert msg.get_type() == "SYS_STATUS" and msg.battery_remaining == -1


def test_mavsdk_sees_the_battery_drain_into_return_then_land():
    """MAVSDK's Telemetry.battery() and flight_mode() on the pair: a 1 Ah pack at 9 % takes
    off, turns critical (return) and then emergency (land), as COM_LOW_BAT_ACT 3 says."""
    import asyncio

    mavsdk = pytest.importorskip("mavsdk", reason="MAVSDK (pip install mavsdk>=4) is not installed")
    del mavsdk
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync, ActionError
    from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync

    async def session(port: int) -> dict:
        seen: dict = {"modes": [], "remaining": []}
        config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        async with Mavsdk(config) as sdk:
            await sdk.add_any_connection(f"udpout://127.0.0.1:{port}")
            drone = await sdk.first_autopilot(timeout_s=10.0)
            assert drone is not None
            action, telemetry = ActionAsync(drone), TelemetryAsync(drone)
            await asyncio.wait_for(telemetry.set_rate_battery(2.0), 5.0)
            for _ in range(50):  # the first state may still be on its way
                try:
                    await asyncio.wait_for(action.arm(), 5.0)
                    break
                except (ActionError, asyncio.TimeoutError):
                    await asyncio.sleep(0.2)
            await asyncio.wait_for(action.set_takeoff_altitude(5.0), 5.0)
            await asyncio.wait_for(action.takeoff(), 5.0)
            deadline = asyncio.get_running_loop().time() + 60.0
            while asyncio.get_running_loop().time() < deadline:
                battery = await telemetry.battery()
                if math.isfinite(battery.remaining_percent):  # NaN before the first BATTERY_STATUS
                    seen["remaining"].append(battery.remaining_percent)
                seen["voltage"] = battery.voltage_v
                mode = await telemetry.flight_mode()
                if not seen["modes"] or seen["modes"][-1] != mode:
                    seen["modes"].append(mode)
                if mode == FlightMode.LAND:
                    break
                await asyncio.sleep(0.1)  # a poll interval of the getters
        seen["FlightMode"] = FlightMode
        return seen

    port = free_udp_port()
    with Process(hexlink_command("sitl", "--speed", "5", "--gcs-port", str(port), "--battery-soc", "0.09",
                                 "--battery-capacity", "1")) as sitl:
        sitl.wait_line(r"ground stations on", 30.0)
        seen = asyncio.run(asyncio.wait_for(session(port), 90.0))
    modes = seen["FlightMode"]
    assert modes.RETURN_TO_LAUNCH in seen["modes"] and seen["modes"][-1] == modes.LAND
    assert seen["modes"].index(modes.RETURN_TO_LAUNCH) > seen["modes"].index(modes.TAKEOFF)
    assert seen["remaining"][0] == pytest.approx(9.0, abs=0.6)
    assert seen["remaining"][-1] < 5.5
    assert 18.0 < seen["voltage"] < 25.2  # a 6S pack, sagging under load
