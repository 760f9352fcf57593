"""BATTERY_STATUS both ways: the plant's battery to the companion, the vehicle's to ground stations.

A battery monitor (a power module and its flight controller, or a smart battery) reports
the pack as MAVLink's BATTERY_STATUS. The plant (``sim/battery.py``) sends one over the
plant link at a low rate (:data:`PLANT_BATTERY_PERIOD_S`, with the state of that moment);
the companion reads it (:func:`read_battery_status`) and hands the
:class:`BatteryReading` to the vehicle, which sends its own BATTERY_STATUS (with the charge
state its thresholds give) to ground stations. One codec for both: :func:`battery_status`.

Fields, as MAVLink defines them: ``voltages`` mV per cell, cells 1..10 (UINT16_MAX unused),
``voltages_ext`` cells 11..14 (0 unused); ``current_battery`` cA (-1: not measured);
``current_consumed`` mAh; ``energy_consumed`` hJ; ``battery_remaining`` % (-1: not
known); ``time_remaining`` s (0: not known); ``temperature`` INT16_MAX (not measured);
``type`` LIPO, ``battery_function`` ALL, ``id`` 0. Every cell of the pack is reported with
the pack's mean cell voltage (the model has one pack, not cells that differ).

A reading is refused (None) when it has no finite positive voltage; other fields that are
"not known" become NaN (current, consumption, remaining) or inf (time remaining). Packing
never raises: values are clamped to their field's range, NaN travels as "not known".
"""

from __future__ import annotations

import math
from typing import NamedTuple

from pymavlink.dialects.v20 import common as mavlink2

from hexlink.message_layout import MessageLayout

__all__ = [
    "BATTERY_STATUS_ID",
    "BATTERY_STATUS_LAYOUT",
    "MAX_CELLS",
    "PLANT_BATTERY_PERIOD_S",
    "BatteryReading",
    "battery_status",
    "read_battery_status",
]

BATTERY_STATUS_ID: int = mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS
BATTERY_STATUS_LAYOUT = MessageLayout(mavlink2.MAVLink_battery_status_message)
MAX_CELLS = 14
PLANT_BATTERY_PERIOD_S = 0.5
"""The plant's BATTERY_STATUS period, plant time (2 Hz: PX4 reacts to battery levels on
the scale of seconds)."""

_UINT16_MAX = 0xFFFF
_INT16_MAX = 0x7FFF
_INT32_MAX = 0x7FFFFFFF
_CELLS_IN_VOLTAGES = 10
# Wire order (MessageLayout.unpack): current_consumed, energy_consumed, temperature,
# voltages[10], current_battery, id, battery_function, type, battery_remaining,
# time_remaining, charge_state, voltages_ext[4], mode, fault_bitmask.
_CONSUMED, _ENERGY, _VOLTAGES, _CURRENT, _REMAINING, _TIME_LEFT, _CHARGE, _EXT = 0, 1, 3, 13, 17, 18, 19, 20


class BatteryReading(NamedTuple):
    """The pack as its monitor reports it.

    voltage_v : terminal voltage of the pack (under load), V.
    cells : cells in series (1..14).
    current_a : current drawn, A (NaN: not measured).
    consumed_mah : charge drawn since start, mAh (NaN: not measured).
    consumed_j : energy drawn since start, J (NaN: not measured).
    remaining : state of charge, 0..1 (NaN: not known).
    time_remaining_s : s at the present drain (inf: not known or nothing drawn).
    """

    voltage_v: float
    cells: int
    current_a: float
    consumed_mah: float
    consumed_j: float
    remaining: float
    time_remaining_s: float


def _clamp(value: float, low: int, high: int, unknown: int) -> int:
    if not math.isfinite(value):
        return unknown
    return max(low, min(high, round(value)))


def battery_status(reading: BatteryReading, charge_state: int = mavlink2.MAV_BATTERY_CHARGE_STATE_UNDEFINED,
                   battery_id: int = 0) -> mavlink2.MAVLink_battery_status_message:
    """BATTERY_STATUS of ``reading`` (module docstring: fields), with MAV_BATTERY_CHARGE_STATE
    ``charge_state``."""
    cells = max(1, min(MAX_CELLS, int(reading.cells)))
    cell_mv = _clamp(reading.voltage_v / cells * 1000.0, 0, _UINT16_MAX - 1, _UINT16_MAX)
    voltages = [cell_mv if i < cells else _UINT16_MAX for i in range(_CELLS_IN_VOLTAGES)]
    ext = [cell_mv if _CELLS_IN_VOLTAGES + i < cells else 0 for i in range(4)]
    remaining = reading.remaining * 100.0
    time_left = reading.time_remaining_s
    return mavlink2.MAVLink_battery_status_message(
        battery_id, mavlink2.MAV_BATTERY_FUNCTION_ALL, mavlink2.MAV_BATTERY_TYPE_LIPO, _INT16_MAX, voltages,
        _clamp(reading.current_a * 100.0, 0, _INT16_MAX, -1),
        _clamp(reading.consumed_mah, 0, _INT32_MAX, -1),
        _clamp(reading.consumed_j / 100.0, 0, _INT32_MAX, -1),
        _clamp(remaining, 0, 100, -1),
        _clamp(time_left, 1, _INT32_MAX, 0) if time_left > 0.0 else 0,
        charge_state, ext, 0, 0)


def read_battery_status(values: tuple) -> BatteryReading | None:
    """The :class:`BatteryReading` of BATTERY_STATUS wire values
    (:meth:`BATTERY_STATUS_LAYOUT.unpack <hexlink.wire.MessageLayout.unpack>`), or None
    without a voltage."""
    cells_mv = [v for v in values[_VOLTAGES:_VOLTAGES + _CELLS_IN_VOLTAGES] if v != _UINT16_MAX]
    cells_mv += [v for v in values[_EXT:_EXT + 4] if v != 0]
    if not cells_mv:
        return None
    voltage = sum(cells_mv) / 1000.0
    if not voltage > 0.0:
        return None
    current = values[_CURRENT]
    consumed = values[_CONSUMED]
    energy = values[_ENERGY]
    remaining = values[_REMAINING]
    time_left = values[_TIME_LEFT]
    return BatteryReading(
        voltage, len(cells_mv),
        current / 100.0 if current >= 0 else math.nan,
        float(consumed) if consumed >= 0 else math.nan,
        energy * 100.0 if energy >= 0 else math.nan,
        remaining / 100.0 if 0 <= remaining <= 100 else math.nan,
        float(time_left) if time_left > 0 else math.inf)
