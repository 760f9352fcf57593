"""One airframe's plant as both runners step it: body state, rotor state, rotor failures.

The in-process runner (:mod:`sim.closed_loop`) and the MAVLink plant (:mod:`sim.plant`)
both hold a :class:`PlantModel` and call :meth:`PlantModel.advance` with the thrusts the
controller commanded, held for N physics steps; so a lockstep pair and an in-process run
integrate the same numbers in the same order, and differ only by what the link does to the
controller's inputs (float32).

Time is counted in whole physics steps (``t = steps / physics_rate_hz``), as the plant
link stamps it. Rotor dynamics and failures are :mod:`sim.rotors`'s. Two paths:

* ideal rotors (time constant 0): the commanded thrusts, each times its rotor's
  effectiveness, are the rotors' thrusts at once, held for the whole call, so the planar
  plant sums their wrench once per control period (:func:`sim.planar_hex.step_held`). With
  every rotor whole these are exactly the numbers of the plants before rotor dynamics.
* lagging rotors: each physics step first moves every rotor's speed along its lag, then
  integrates one RK4 step with the thrusts of those speeds.

A failure takes effect at the first physics step at or after its time
(:func:`sim.rotors.failure_step`); :meth:`PlantModel.inject` fails (or restores) a rotor at
the next physics step. :attr:`PlantModel.failures` lists each one as it took effect.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from hexlink.airframe import Airframe, OmniHexParams, PlanarHexParams
from hexlink.geometry import euler_to_quat
from hexlink.state import VehicleState
from sim import omni_hex, planar_hex
from sim.motors import clamp_thrusts
from sim.rotors import (
    ROTOR_COUNT,
    MotorFailure,
    check_effectiveness,
    check_rotor,
    check_time_constant,
    failure_step,
    lag_gain,
    speed_limits_radps,
    thrust_coefficient,
)
from sim.wind import CALM, Wind

__all__ = ["PlantModel"]


class PlantModel:
    """One airframe's plant: body state ``x``, rotor speeds, rotor effectiveness, sim time.

    Parameters
    ----------
    airframe : PlanarHexParams or OmniHexParams, the plant's truth, rotor time constant
        (``motor_time_constant_s``) included.
    physics_rate_hz : RK4 steps per second.
    wind, velocity_product_terms : the planar plant's aerodynamics (:mod:`sim.aero_options`);
        the omni plant has none (ValueError).
    failures : scheduled :class:`sim.rotors.MotorFailure` s.
    start_step : physics steps since t = 0 (a run that goes on from another).
    state : the body state (default: landed at home).
    rotor_speeds_radps, effectiveness : six each (default: at rest, all whole).
    """

    def __init__(
        self,
        airframe: Airframe,
        physics_rate_hz: int = 1000,
        *,
        wind: Wind = CALM,
        velocity_product_terms: bool = False,
        failures: Sequence[MotorFailure] = (),
        start_step: int = 0,
        state: Sequence[float] | None = None,
        rotor_speeds_radps: Sequence[float] | None = None,
        effectiveness: Sequence[float] | None = None,
    ) -> None:
        self.airframe = airframe
        self.physics_rate_hz = physics_rate_hz
        self.dt_s = 1.0 / physics_rate_hz
        self.planar = isinstance(airframe, PlanarHexParams)
        # What each airframe's step takes (the other one is never used).
        self._planar_config = planar_hex.PlanarPlantConfig()
        self._omni_params = OmniHexParams()
        self._omni_config = omni_hex.OmniPlantConfig(self._omni_params)
        if isinstance(airframe, PlanarHexParams):
            self._planar_config = planar_hex.PlanarPlantConfig(airframe, wind, velocity_product_terms)
        elif isinstance(airframe, OmniHexParams):
            if velocity_product_terms:
                raise ValueError("the velocity-product terms are seed 000's: the omni-hex plant has none")
            self._omni_params = airframe
            self._omni_config = omni_hex.OmniPlantConfig(airframe, wind)
        else:  # pragma: no cover - load_airframe makes only these two
            raise TypeError(f"no plant for airframe {airframe!r}")
        self.time_constant_s = check_time_constant(airframe.motor_time_constant_s)
        self._gain = lag_gain(self.time_constant_s, self.dt_s)
        self._k = thrust_coefficient(airframe)
        self._w_low, self._w_high = speed_limits_radps(airframe)
        self.thrust_max_n = airframe.thrust_max_n
        # Lowest accepted control on the plant link: 0 for one-way rotors, -1 for reversible.
        self.control_min = airframe.thrust_min_n / airframe.thrust_max_n
        self.steps = start_step
        self.x: list[float] = list(state) if state is not None else self.initial()
        speeds = [0.0] * ROTOR_COUNT if not rotor_speeds_radps else [float(w) for w in rotor_speeds_radps]
        self.rotor_speeds_radps: list[float] = [min(self._w_high, max(self._w_low, w)) for w in speeds]
        self.effectiveness: list[float] = ([1.0] * ROTOR_COUNT if not effectiveness
                                           else [check_effectiveness(e) for e in effectiveness])
        # (step, rotor, effectiveness), in time order (a stable sort keeps the given order).
        schedule = [(failure_step(f.time_s, physics_rate_hz), f.rotor, f.effectiveness) for f in failures]
        self._schedule: list[tuple[int, int, float]] = sorted(schedule, key=lambda e: e[0])
        self._pending: list[tuple[int, float]] = []
        self.failures: list[MotorFailure] = []
        # The ideal rotors' thrusts over the last advance (N), as integrated: what acts on
        # the body at the present state (specific_force_body).
        self._held_thrusts_n: list[float] = self.rotor_thrusts_n()

    # --- reading -------------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        return self.steps * self.dt_s

    def initial(self) -> list[float]:
        """Landed at home, at rest."""
        return planar_hex.initial_state() if self.planar else omni_hex.initial_state()

    def state(self, t_s: float, x: Sequence[float]) -> VehicleState:
        """The :class:`VehicleState` of body state ``x`` at ``t_s``, as controllers read it."""
        if self.planar:
            return planar_hex.to_vehicle_state(t_s, x)
        return omni_hex.to_vehicle_state(t_s, x)

    def vehicle_state(self) -> VehicleState:
        """The state now."""
        return self.state(self.time_s, self.x)

    def rotor_thrusts_n(self) -> list[float]:
        """Each rotor's thrust at its present speed, N (``k w |w|``)."""
        k = self._k
        return [k * w * abs(w) for w in self.rotor_speeds_radps]

    def specific_force_body(self) -> tuple[float, float, float]:
        """What an accelerometer at the centre of mass reads now: the specific force in the
        body frame (FRD, m/s^2), ``R^T (a - g)`` with ``g = (0, 0, g)`` NED.

        ``a`` is the airframe's own dynamics (its derivative) at the present state and time,
        under the thrusts acting now (lagging rotors: those of their present speeds; ideal
        rotors: the thrusts held over the last :meth:`advance`, the ones that brought the
        state here) and the wind: exact, not a difference of velocities. On the ground,
        where the plant holds a vehicle that its rotors do not lift (``apply_ground`` of
        each plant: no motion, the ground carries the rest of the weight), ``a = 0``: the
        accelerometer reads the ground's push, ``R^T (0, 0, -g)``, so ``(0, 0, -g)``
        sitting level. Reads the state only; nothing changes.
        """
        airframe = self.airframe
        g = airframe.gravity_mps2
        x = self.x
        t = self.time_s
        if self.time_constant_s == 0.0:
            thrusts = self._held_thrusts_n
        else:
            thrusts = self.rotor_thrusts_n()
        if self.planar:
            thrusts = clamp_thrusts(thrusts, airframe.thrust_min_n, airframe.thrust_max_n)
            q = euler_to_quat(x[10], x[8], x[6])
            if x[4] >= 0.0 and sum(thrusts) * math.cos(x[8]) * math.cos(x[10]) <= airframe.mass_kg * g:
                a_n, a_e, a_d = 0.0, 0.0, 0.0  # landed: planar_hex.apply_ground's test
            else:
                dx = planar_hex.derivative(t, x, thrusts, self._planar_config)
                a_n, a_e, a_d = dx[1], dx[3], dx[5]
        else:
            thrusts = omni_hex.clamp_thrusts(thrusts, self._omni_params)
            q = (x[6], x[7], x[8], x[9])
            if x[2] >= 0.0 and not _omni_lifting(q, thrusts, self._omni_params):
                a_n, a_e, a_d = 0.0, 0.0, 0.0  # landed: omni_hex.apply_ground's test
            else:
                dx = omni_hex.derivative(t, x, thrusts, self._omni_config)
                a_n, a_e, a_d = dx[3], dx[4], dx[5]
        return _to_body(q, a_n, a_e, a_d - g)

    # --- changing ------------------------------------------------------------------------

    def inject(self, rotor: int, effectiveness: float) -> None:
        """Rotor ``rotor`` (1..6) keeps ``effectiveness`` (0..1; 1 restores it) from the
        next physics step on. :class:`sim.rotors.RotorError` for a bad value."""
        self._pending.append((check_rotor(rotor), check_effectiveness(effectiveness)))

    def reset(self) -> None:
        """Back landed at home with the rotors at rest (failures stay as they are)."""
        self.x = self.initial()
        self.rotor_speeds_radps = [0.0] * ROTOR_COUNT
        self._held_thrusts_n = [0.0] * ROTOR_COUNT

    def advance(self, thrusts_n: Sequence[float], steps: int) -> None:
        """``steps`` physics steps with the commanded ``thrusts_n`` (N, clamped to the
        rotor limits here; NaN is a stopped rotor) held."""
        airframe = self.airframe
        if self.planar:
            command = clamp_thrusts(thrusts_n, airframe.thrust_min_n, airframe.thrust_max_n)
        else:
            command = omni_hex.clamp_thrusts(thrusts_n, self._omni_params)
        end = self.steps + steps
        while self.steps < end:
            stop = self._apply_due(end)
            if self.time_constant_s == 0.0:
                self._advance_ideal(command, stop - self.steps)
            else:
                self._advance_lagging(command, stop - self.steps)

    def _apply_due(self, end: int) -> int:
        """Apply the failures due at this step; the step before which the next one falls
        (or ``end``)."""
        now = self.steps
        for rotor, effectiveness in self._pending:
            self._fail(rotor, effectiveness)
        self._pending = []
        schedule = self._schedule
        while schedule and schedule[0][0] <= now:
            _, rotor, effectiveness = schedule.pop(0)
            self._fail(rotor, effectiveness)
        if schedule and schedule[0][0] < end:
            return schedule[0][0]
        return end

    def _fail(self, rotor: int, effectiveness: float) -> None:
        self.effectiveness[rotor - 1] = effectiveness
        # Stamped steps / rate, the nearest float to the step's time (steps * dt may be an
        # ulp off, 1001 * 0.001 = 1.0010000000000001).
        self.failures.append(MotorFailure(rotor, self.steps / self.physics_rate_hz, effectiveness))

    def _advance_ideal(self, command: list[float], steps: int) -> None:
        e = self.effectiveness
        if e[0] == e[1] == e[2] == e[3] == e[4] == e[5] == 1.0:
            thrusts = command
        else:
            thrusts = [ei * f for ei, f in zip(e, command)]
        k = self._k
        self._held_thrusts_n = list(thrusts)
        self.rotor_speeds_radps = [math.copysign(math.sqrt(abs(f) / k), f) for f in thrusts]
        t0 = self.steps * self.dt_s
        dt = self.dt_s
        if self.planar:
            self.x = planar_hex.step_held(t0, self.x, thrusts, self._planar_config, dt, steps)
        else:
            x, omni = self.x, self._omni_config
            for j in range(steps):
                x = omni_hex.step(t0 + j * dt, x, thrusts, omni, dt)
            self.x = x
        self.steps += steps

    def _advance_lagging(self, command: list[float], steps: int) -> None:
        k, gain, dt = self._k, self._gain, self.dt_s
        # The speed each rotor is driven to: that of the thrust it can still give (E f).
        target = [math.copysign(math.sqrt(abs(ei * f) / k), f) for ei, f in zip(self.effectiveness, command)]
        w = self.rotor_speeds_radps
        x = self.x
        t0 = self.steps * dt
        if self.planar:
            # The same steps on plain floats (planar_hex.step_lagging: the rotors' lag, their
            # thrusts clamped, one RK4 step, the ground, physics step by physics step).
            x, w = planar_hex.step_lagging(t0, x, w, target, gain, k, self._planar_config, dt, steps)
        else:
            omni = self._omni_config
            for j in range(steps):
                w = [wi + (ci - wi) * gain for wi, ci in zip(w, target)]
                thrusts = [k * wi * abs(wi) for wi in w]
                x = omni_hex.step(t0 + j * dt, x, thrusts, omni, dt)
        self.rotor_speeds_radps = w
        self.x = x
        self.steps += steps


def _omni_lifting(q: tuple[float, float, float, float], thrusts: list[float], params: OmniHexParams) -> bool:
    """The omni plant's lift-off test (its ``apply_ground``): the rotors' net NED force
    points up by more than the weight."""
    (fx, fy, fz), _ = omni_hex.wrench_from_thrusts(thrusts, params)
    qw, qx, qy, qz = q
    down = 2.0 * (qx * qz - qw * qy) * fx + 2.0 * (qy * qz + qw * qx) * fy
    down += (1.0 - 2.0 * (qx * qx + qy * qy)) * fz
    return -down > params.mass_kg * params.gravity_mps2


def _to_body(q: tuple[float, float, float, float], n: float, e: float, d: float) -> tuple[float, float, float]:
    """The NED vector (n, e, d) in the body frame: R(q)^T v (rows of R^T: the body axes)."""
    w, x, y, z = q
    return (
        (1.0 - 2.0 * (y * y + z * z)) * n + 2.0 * (x * y + w * z) * e + 2.0 * (x * z - w * y) * d,
        2.0 * (x * y - w * z) * n + (1.0 - 2.0 * (x * x + z * z)) * e + 2.0 * (y * z + w * x) * d,
        2.0 * (x * z + w * y) * n + 2.0 * (y * z - w * x) * e + (1.0 - 2.0 * (x * x + y * y)) * d,
    )
