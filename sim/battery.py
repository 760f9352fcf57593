"""The plant's battery: a LiPo pack drained by the rotors' power (issue 15).

Pure functions and one small stepping object, no clock: the plant calls
:meth:`Battery.advance` once per control period with the rotors' thrusts, and packs
:meth:`Battery.reading` as BATTERY_STATUS (:mod:`hexlink.battery_link`) at a low rate.
The battery does not act on the physics: the rotors give the thrust commanded whatever the
voltage (a flight with a battery is the flight without one).

The model
---------
* Power per rotor, from momentum theory with a figure of merit (Leishman, *Principles of
  Helicopter Aerodynamics*, 2nd ed., 2006, eqs. 2.14 and 2.50): the ideal induced power of
  a rotor of disk area ``A`` giving thrust ``T`` in hover is ``T^1.5 / sqrt(2 rho A)``; a
  real rotor needs that divided by its figure of merit (0.5-0.7 for small propellers; we
  take 0.6), and the battery gives that divided by the motor and ESC efficiency (0.8).
  Reversing rotors (omni-hex) count ``|T|``. Forward flight needs somewhat less (induced
  velocity falls with airspeed) and climbs more; both are left out: hover power at every
  instant, a slightly pessimistic drain.
* Avionics (flight controller, companion computer, radios): a constant power.
* The pack: ``cells`` LiPo cells in series. Open-circuit voltage of a cell as a function
  of its state of charge, Chen and Rincon-Mora's fit for a lithium-ion polymer cell
  (*Accurate electrical battery model capable of predicting runtime and I-V performance*,
  IEEE Trans. Energy Conversion 21(2), 2006, eq. 6 with the fitted coefficients of their
  Fig. 7): ``V_oc(s) = -1.031 exp(-35 s) + 3.685 + 0.2156 s - 0.1178 s^2 + 0.3201 s^3``,
  4.10 V full, 3.80 V at half charge, falling steeply below 10 %. A series resistance ``R``
  (per cell, times the cell count) makes the terminal voltage sag under load:
  ``V = V_oc - I R``.
* Current: the pack delivers the electrical power ``P``, so ``P = V I = (V_oc - I R) I``;
  the smaller root is ``I = (V_oc - sqrt(V_oc^2 - 4 R P)) / (2 R)``. Past the pack's largest
  power ``V_oc^2 / 4R`` the current is that of the largest power, ``V_oc / 2R``.
* Charge: coulomb counting, ``consumed += I dt``; the state of charge is the start's less
  what was consumed over the capacity (below 0 the cell's voltage is taken at 0: the pack
  is flat). Time remaining: the charge left over a current smoothed with a 10 s time
  constant (the instantaneous one swings with every manoeuvre).

Default packs (:func:`default_battery`), one per airframe kind, sized as such vehicles fly:

* planar-hex (6 kg, hover about 9.8 N per rotor): 6S 10 Ah, 15 inch propellers, as DJI's
  S900 hexrotor (4.7-8.2 kg take-off weight, 15 inch propellers, 6S 10-20 Ah LiPo, its
  published specifications); 3 mOhm per cell (a 10 Ah hobby pack's usual 2-5 mOhm); 10 W
  of avionics. Hover: about 740 W, 31 A at 24 V, some 19 minutes from full.
* omni-hex (0.5 kg): 3S 2.1 Ah, 8 inch propellers, as the AscTec Hummingbird (0.5 kg, the
  airframe rotorpy models, whose drag seed 001's body drag is compared with); 15 mOhm per
  cell; 5 W.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

from hexlink.battery_link import MAX_CELLS, BatteryReading

__all__ = [
    "DEFAULT_BATTERIES",
    "MAX_CELLS",
    "Battery",
    "BatteryReading",
    "BatterySpec",
    "BatteryState",
    "battery_current_a",
    "cell_open_circuit_v",
    "default_battery",
    "electrical_power_w",
    "rotor_power_w",
]

_CURRENT_TAU_S = 10.0  # smoothing of the current behind the time remaining


@dataclass(frozen=True)
class BatterySpec:
    """One battery pack and the power model that drains it (module docstring).

    Attributes
    ----------
    cells : LiPo cells in series (1..14).
    capacity_ah : rated capacity, Ah.
    cell_resistance_ohm : series resistance of one cell, ohm.
    start_soc : state of charge at t = 0 (0..1].
    rotor_radius_m : propeller radius, m (disk area ``pi r^2``).
    figure_of_merit : ideal over actual rotor power (0..1].
    drive_efficiency : shaft power over battery power of motor and ESC (0..1].
    avionics_w : constant electrical load besides the rotors, W.
    air_density_kgpm3 : kg/m^3.
    """

    cells: int
    capacity_ah: float
    cell_resistance_ohm: float
    rotor_radius_m: float
    start_soc: float = 1.0
    figure_of_merit: float = 0.6
    drive_efficiency: float = 0.8
    avionics_w: float = 10.0
    air_density_kgpm3: float = 1.225

    def __post_init__(self) -> None:
        if not (isinstance(self.cells, int) and 1 <= self.cells <= MAX_CELLS):
            raise ValueError(f"a pack has 1 to {MAX_CELLS} cells, not {self.cells!r}")
        for name, low, high in (("capacity_ah", 0.0, 1000.0), ("cell_resistance_ohm", 0.0, 10.0),
                                ("rotor_radius_m", 0.0, 10.0), ("start_soc", 0.0, 1.0),
                                ("figure_of_merit", 0.0, 1.0), ("drive_efficiency", 0.0, 1.0),
                                ("air_density_kgpm3", 0.0, 10.0)):
            value = getattr(self, name)
            if not (low < value <= high):
                raise ValueError(f"{name} must be in ({low:g}, {high:g}], not {value!r}")
        if not (0.0 <= self.avionics_w <= 10_000.0):
            raise ValueError(f"avionics_w must be in [0, 10000] W, not {self.avionics_w!r}")

    @property
    def disk_area_m2(self) -> float:
        return math.pi * self.rotor_radius_m * self.rotor_radius_m

    def with_options(self, capacity_ah: float | None = None, start_soc: float | None = None) -> BatterySpec:
        """This pack with another capacity and/or starting charge (None: unchanged)."""
        return replace(self, capacity_ah=self.capacity_ah if capacity_ah is None else capacity_ah,
                       start_soc=self.start_soc if start_soc is None else start_soc)


DEFAULT_BATTERIES: dict[str, BatterySpec] = {
    "planar-hex": BatterySpec(cells=6, capacity_ah=10.0, cell_resistance_ohm=0.003,
                              rotor_radius_m=0.1905, avionics_w=10.0),
    "omni-hex": BatterySpec(cells=3, capacity_ah=2.1, cell_resistance_ohm=0.015,
                            rotor_radius_m=0.1016, avionics_w=5.0),
}
"""The pack of each airframe kind (module docstring: sizes and sources)."""


def default_battery(airframe_kind: str) -> BatterySpec:
    """The default pack of ``airframe_kind`` (KeyError for a kind without one)."""
    return DEFAULT_BATTERIES[airframe_kind]


def cell_open_circuit_v(soc: float) -> float:
    """Open-circuit voltage of one LiPo cell at state of charge ``soc`` (0..1, clamped), V
    (Chen and Rincon-Mora 2006, module docstring)."""
    s = 0.0 if not soc > 0.0 else (1.0 if soc > 1.0 else soc)
    return -1.031 * math.exp(-35.0 * s) + 3.685 + 0.2156 * s - 0.1178 * s * s + 0.3201 * s * s * s


def rotor_power_w(thrust_n: float, spec: BatterySpec) -> float:
    """Shaft power of one rotor giving ``thrust_n`` (N, either sign) in hover, W:
    ``|T|^1.5 / sqrt(2 rho A) / FM`` (module docstring). NaN counts as 0."""
    t = abs(thrust_n)
    if not t > 0.0 or math.isinf(t):
        return 0.0
    return t * math.sqrt(t) / math.sqrt(2.0 * spec.air_density_kgpm3 * spec.disk_area_m2) / spec.figure_of_merit


def electrical_power_w(thrusts_n: Sequence[float], spec: BatterySpec) -> float:
    """What the pack must deliver for these rotor thrusts, avionics included, W."""
    shaft = 0.0
    for t in thrusts_n:
        shaft += rotor_power_w(t, spec)
    return shaft / spec.drive_efficiency + spec.avionics_w


def battery_current_a(power_w: float, open_circuit_v: float, resistance_ohm: float) -> float:
    """The current that delivers ``power_w`` from a source of ``open_circuit_v`` behind
    ``resistance_ohm`` (the smaller root; the largest-power current beyond it), A."""
    if not power_w > 0.0 or not open_circuit_v > 0.0:
        return 0.0
    if resistance_ohm <= 0.0:
        return power_w / open_circuit_v
    disc = open_circuit_v * open_circuit_v - 4.0 * resistance_ohm * power_w
    if disc <= 0.0:
        return open_circuit_v / (2.0 * resistance_ohm)
    return (open_circuit_v - math.sqrt(disc)) / (2.0 * resistance_ohm)


class BatteryState(NamedTuple):
    """What the pack has been through: charge and energy drawn, the last current."""

    consumed_ah: float = 0.0
    consumed_j: float = 0.0
    current_a: float = 0.0
    smoothed_current_a: float = 0.0
    voltage_v: float = math.nan  # terminal voltage at the last step (NaN: never stepped)


class Battery:
    """A :class:`BatterySpec` drained step by step (module docstring).

    Parameters
    ----------
    spec : the pack and its power model.
    """

    def __init__(self, spec: BatterySpec) -> None:
        self.spec = spec
        self.state = BatteryState(voltage_v=spec.cells * cell_open_circuit_v(spec.start_soc))
        # What rotor_power_w and electrical_power_w compute from the spec on every call, once
        # (the same operations on the same numbers: the same bits), for advance, which runs
        # every control period of the plant.
        self._rotor_root = math.sqrt(2.0 * spec.air_density_kgpm3 * spec.disk_area_m2)
        self._resistance_ohm = spec.cells * spec.cell_resistance_ohm
        self._gains: dict[float, float] = {}  # dt_s -> the current filter's gain

    @property
    def soc(self) -> float:
        """State of charge now (may go below 0 on a flat pack)."""
        spec = self.spec
        return spec.start_soc - self.state.consumed_ah / spec.capacity_ah

    def advance(self, thrusts_n: Sequence[float], dt_s: float) -> None:
        """``dt_s`` seconds drawn at the rotor thrusts ``thrusts_n`` (N; the plant passes the
        thrusts at the end of each control period), at the state of charge of its start."""
        spec = self.spec
        state = self.state
        ocv = spec.cells * cell_open_circuit_v(spec.start_soc - state.consumed_ah / spec.capacity_ah)
        resistance = self._resistance_ohm
        # electrical_power_w written out with the spec's constants taken once.
        shaft = 0.0
        root, merit = self._rotor_root, spec.figure_of_merit
        for thrust in thrusts_n:
            t = abs(thrust)
            if t > 0.0 and t != math.inf:  # NaN and infinity count as 0 (rotor_power_w)
                shaft += t * math.sqrt(t) / root / merit
        power = shaft / spec.drive_efficiency + spec.avionics_w
        current = battery_current_a(power, ocv, resistance)
        voltage = ocv - current * resistance
        if not dt_s > 0.0:
            self.state = state._replace(current_a=current, voltage_v=voltage)
            return
        gain = self._gains.get(dt_s)
        if gain is None:
            gain = self._gains[dt_s] = 1.0 - math.exp(-dt_s / _CURRENT_TAU_S)
        previous = state.smoothed_current_a if state.consumed_ah > 0.0 else current  # the first step starts it
        smoothed = previous + (current - previous) * gain
        self.state = BatteryState(state.consumed_ah + current * dt_s / 3600.0,
                                  state.consumed_j + voltage * current * dt_s, current, smoothed, voltage)

    def reading(self) -> BatteryReading:
        """The pack now, as its monitor would report it."""
        spec = self.spec
        state = self.state
        soc = self.soc
        remaining = 0.0 if soc < 0.0 else soc
        current = state.smoothed_current_a
        left_ah = remaining * spec.capacity_ah
        time_left = left_ah * 3600.0 / current if current > 1e-9 else math.inf
        return BatteryReading(state.voltage_v, spec.cells, state.current_a, state.consumed_ah * 1000.0,
                              state.consumed_j, remaining, time_left)
