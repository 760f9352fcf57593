"""Rotor-failure detection and isolation from the state the companion sees (issue 12, item 3).

The companion knows the thrusts it commanded and sees the vehicle's state every control
period; nobody tells it that a rotor lost effectiveness. :class:`FaultDetector` finds out
which rotor, how much of its thrust is left (the effectiveness E; 0 = stopped) and when.
It is a pure function of the state, its memory and its parameters, like the control laws.

Method: a model-based residual (the parity-equation idea of Isermann, *Fault-Diagnosis
Systems*, Springer 2006, ch. 10: compare what the inputs should have done with what the
outputs show), attributed to one rotor by a least-squares fit along that rotor's column of
the allocation, and accumulated by Page's CUSUM test (Basseville and Nikiforov, *Detection
of Abrupt Changes*, 1993, sec. 2.2).

1. **Prediction.** Each rotor's speed follows the speed of its command through the
   first-order lag the model believes (``motor_time_constant_s``; 0 = the ideal rotor), and
   thrust follows speed, ``f = k_f w |w|`` (the rotor model of issue 12 item 1; the omni
   rotors reverse through zero). The command is held over a control period, so the lag is
   integrated exactly over it, and the rotors' *mean* thrust over the period is what the
   change of state over that period reflects. The same lag is also run with the time
   constant ``motor_time_constant_factor`` times slower and faster: the band between them is
   what an uncertain lag could explain.
2. **Measurement.** The wrench the rotors gave, from two successive states: the force from
   the velocity change (``m (dv/dt - g e3)``, into the body frame at the period's mean
   attitude), the moments from the change of the rates through the airframe's equations.
   * Planar (seed 000): the measurable wrench is 4-dimensional, (U1, U2, U3, U4) of eq. 3.
     U1 is the body-z component of the force plus eq. 1's drag along body z; the moments
     invert eq. 5's angular equations as the plant and the locomotion loop write them
     (Euler angle accelerations, the rotation drag, the cross-coupling and the gyroscopic
     G_r terms; errata 5, 6, 8 of docs/errata.md), at the period's mean rates.
   * Omni (seed 001): the whole FRD wrench (eqs. 11 and 13, ``tau = J dw/dt + w x J w``),
     less the body drag at the airspeed through the wind learnt so far, taken through eq.
     9's exact inverse of Gamma to the thrust each rotor appears to have given; the residual
     is then per rotor already.
   * Omni wind (``wind_time_constant_s``): at 26 m/s a 5 m/s wind and its gusts move the
     drag by ``K (2 V w + w^2)``, more than the unseen-wind allowance (step 4) can hide,
     and an allowance that grew with the airspeed would hide a lost rotor as well. So the
     detector estimates the wind as the autopilots do without an airspeed sensor, from the
     drag model and the force (PX4's ``Ekf::fuseDrag``, EKF/drag_fusion.cpp, and ArduPilot's
     ``NavEKF3_core::FuseDragForces``: a horizontal wind, north and east, the vertical taken
     as still). Here the thrusts are known, so the residual *force* ``e`` (seen less
     predicted, in the body) is the drag the model lacks; one Gauss-Newton step on ``D(u) =
     K |u| u``, ``u = R' (v - w)``, gives the change of wind that explains it
     (:func:`hexlink.control.fault_wind.wind_correction`), and the estimate takes ``dt /
     wind_time_constant_s`` of that step each period: a first-order observer of the
     disturbance, which is then decoupled from the residual instead of widening the
     threshold (the disturbance-estimation route of Chen and Patton, *Robust Model-Based
     Fault Diagnosis for Dynamic Systems*, Kluwer 1999, ch. 3). What tells the two apart:
     a drag is a force along the airspeed with no moment (sim.omni_hex), which eq. 9 gives
     to the two rotors of a pair alike; a rotor's loss is a force *and* a moment (its column
     of Gamma: the loss on one rotor of the pair, none on the other), and abrupt (the
     rotor's lag, tens of ms) where the estimate is slow (0.5 s). So the estimate learns
     only from a period whose residual has no moment (the two rotors of every pair within
     ``wind_moment_gate_n`` of each other) while every rotor's CUSUM is at zero, and not
     once a fault is latched: a loss, once suspected or showing its moment, is not
     explained away as wind (both EKFs likewise leave out a drag sample whose innovation
     fails its gate).
3. **Attribution.** If rotor i keeps the fraction E of its thrust, the residual (predicted
   minus measured) is ``rho m_i c_i``: rho = 1 - E, m_i the rotor's predicted mean thrust,
   c_i its column of the allocation (eq. 34 planar, Gamma omni). Each period gives, per
   rotor, the weighted least-squares fit of rho, ``c_i' W r / (m_i c_i' W c_i)``. The planar
   W weighs the moments far above the total thrust (``thrust_sigma_n`` against
   ``moment_sigma_nm``): a mass error looks like a thrust loss spread over all six rotors
   but moves no moment, whereas a rotor's loss always moves the moments about its own arm.
   The six planar columns are distinct, so a single loss is isolable; the sign tells rotor
   1 losing thrust from rotor 4 giving more (their moments are opposite), and only losses
   (rho > 0) count. A period's fit is clipped to ``[min_fraction, max_fraction]`` and moved
   towards zero by what the lag band could explain (a mistaken time constant makes every
   quick change of command look like a brief loss).
4. **Accumulation.** Per rotor, a CUSUM (seconds times fraction) of the fit in excess of
   its drift: ``drift_fraction`` (model errors that scale with the thrust: mass, inertia,
   lag) plus ``loss_floor_fraction`` of a hover rotor's thrust over the rotor's own
   thrust (errors that do not: unmodelled drag, gusts, round-off, which would otherwise be
   a large fraction of a small thrust). A stopped rotor carrying its share of the weight
   adds about 0.8 per second, a half-failed one 0.3. A rotor asked for next to nothing can
   never exceed its drift: its loss is then neither visible nor harmful (the omni rotors
   that carry no load in level flight) until it is used.
5. **Decision.** When a rotor's statistic reaches ``evidence_threshold_s``, the failed
   rotor is the one whose fit since its statistic last left zero (the CUSUM's estimate of
   the change time) explains the most of the residual, ``N^2 / D`` of its least-squares
   sums (the generalised likelihood ratio: neighbouring planar columns share part of a
   loss, the failed rotor's own column removes the most); E is 1 minus that fit, ``N /
   D``. The fault is latched: every later step returns it, until a new
   :meth:`FaultDetector.initial_memory`.

What the autopilots do: ArduPilot's motor-loss check (``AP_MotorsMatrix::
check_for_failed_motor``) watches the commands alone (on a hexa or larger, a motor whose
0.5 s low-passed output reaches 1.5 times the mean is lost); PX4's failure detector flags a
motor whose ESC reports too little (or too much) current for its throttle for
``FD_ACT_MOT_TOUT`` (100 ms by default; ``MOTFAIL_TIME`` in later releases). Neither
estimates E, and the companion has neither ESC telemetry nor the mixer's flags: it has the
state and the rigid-body model.

The samples must be taken in the air: on the ground the ground's reaction is a wrench the
model does not know. The caller says so (``in_air``, from the land detector); every sample
on the ground restarts the evidence.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Union

from hexlink.airframe import OmniHexParams, PlanarHexParams
from hexlink.control.fault_memory import (
    SOURCE_DETECTED,
    SOURCE_REPORTED,
    FaultMemory,
    RotorFault,
    Seven,
)
from hexlink.control.fault_settings import DetectorSettings
from hexlink.control.fault_wind import dot6 as _dot6
from hexlink.control.fault_wind import finite as _finite
from hexlink.control.fault_wind import lag_band_n, learn_wind, wind_correction
from hexlink.control.fault_wind import to_body as _to_body
from hexlink.control.omni_allocation import gamma_frd, gamma_frd_inverse
from hexlink.control.rotor_prediction import (
    LagFactors,
    Six,
    lag_factors,
    rotor_speeds,
    rotors_over_period,
)
from hexlink.pickling import reduce_by_init
from hexlink.state import VehicleState

__all__ = [
    "SOURCE_DETECTED",
    "SOURCE_REPORTED",
    "DetectorSettings",
    "FaultDetector",
    "FaultMemory",
    "RotorFault",
]

Four = tuple[float, float, float, float]
_ZERO6: Six = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
_ZERO7: Seven = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
_SQRT3_2 = math.sqrt(3.0) / 2.0
_ZERO3 = (0.0, 0.0, 0.0)


Model = Union[PlanarHexParams, OmniHexParams]  # noqa: UP007 - a runtime alias on 3.10 too


@dataclass(frozen=True)
class FaultDetector:
    """A pure detector: ``step(state, commanded_thrusts_n, memory) -> (memory, fault)``.

    Attributes
    ----------
    model : what the companion believes about the airframe (the plant may differ); planar
        (:class:`PlanarHexParams`) or omni (:class:`OmniHexParams`) picks the measurement
    control_period_s : the period at which ``step`` is called, s
    motor_time_constant_s : the rotor lag the model believes, s (0: thrust follows the
        command at once)
    settings : the thresholds (:class:`DetectorSettings`)
    """

    model: Model
    control_period_s: float = 1.0 / 250.0
    motor_time_constant_s: float = 0.0
    settings: DetectorSettings = field(default_factory=DetectorSettings)
    # Derived once in __post_init__ (the step runs every control period).
    _omni: bool = field(init=False, repr=False, compare=False)
    _k: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _columns: tuple[Four, Four, Four, Four, Four, Four] = field(init=False, repr=False, compare=False)
    _information: Six = field(init=False, repr=False, compare=False)
    _floor_n: float = field(init=False, repr=False, compare=False)
    _gamma_inverse: tuple[Six, Six, Six, Six, Six, Six] = field(init=False, repr=False, compare=False)
    _lag: tuple[LagFactors, LagFactors, LagFactors] = field(init=False, repr=False, compare=False)
    _thrust_coeff: float = field(init=False, repr=False, compare=False)
    _speed_coeff: float = field(init=False, repr=False, compare=False)
    _limits: tuple[float, float, float] = field(init=False, repr=False, compare=False)
    _spin: Six = field(init=False, repr=False, compare=False)
    _gamma_force: tuple[Six, Six, Six] = field(init=False, repr=False, compare=False)
    _drag_coeffs: tuple[float, float, float] = field(init=False, repr=False, compare=False)
    _wind_rate: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.control_period_s) and self.control_period_s > 0.0):
            raise ValueError(f"the control period must be a positive number of seconds, not {self.control_period_s!r}")
        tau = self.motor_time_constant_s
        if not (math.isfinite(tau) and tau >= 0.0):
            raise ValueError(f"the motor time constant must be 0 s or more, not {tau!r}")
        s = self.settings
        p = self.model
        columns: list[Four] = [(0.0, 0.0, 0.0, 0.0)] * 6
        gamma_inverse: list[Six] = [_ZERO6] * 6
        info: list[float] = []
        gamma_force: tuple[Six, Six, Six] = (_ZERO6, _ZERO6, _ZERO6)
        drag_coeffs = _ZERO3
        wind_rate = 0.0
        if isinstance(p, OmniHexParams):
            omni = True
            # Eq. 9 maps the measured wrench to rotor thrusts: W = I in thrust space.
            info = [1.0] * 6
            hover = 0.5 * p.mass_kg * p.gravity_mps2  # a lifting rotor in level hover
            gamma_inverse = [_six(row) for row in gamma_frd_inverse(p.arm_m, p.torque_coeff / p.thrust_coeff)]
            half_rho = 0.5 * p.air_density_kgpm3
            # The body drag the plant has (sim.omni_hex.body_drag: 1/2 rho C_i A_i |u| u_i),
            # so that a fast flight's drag is not read as a lost rotor.
            k: tuple[float, ...] = (p.mass_kg, p.gravity_mps2, p.inertia_x_kgm2, p.inertia_y_kgm2,
                                    p.inertia_z_kgm2, half_rho * p.force_coeff_x * p.area_x_m2,
                                    half_rho * p.force_coeff_y * p.area_y_m2, half_rho * p.force_coeff_z * p.area_z_m2)
            thrust_coeff = p.thrust_coeff
            limits = (p.thrust_min_n, p.thrust_max_n, 0.0)  # a NaN command: the rotor stopped
            # The wind estimate (step 2): Gamma's force rows give the force the predicted
            # thrusts make, the drag's slope what a change of wind does to the force.
            forward = gamma_frd(p.arm_m, p.torque_coeff / p.thrust_coeff)
            gamma_force = (_six(forward[0]), _six(forward[1]), _six(forward[2]))
            drag_coeffs = (k[5], k[6], k[7])
            tc = s.wind_time_constant_s
            # A model without drag: the force says nothing of the wind.
            dragged = k[5] != 0.0 or k[6] != 0.0 or k[7] != 0.0
            wind_rate = 1.0 / tc if tc > 0.0 and s.wind_limit_mps > 0.0 and dragged else 0.0
        else:
            omni = False
            # Eq. 34's columns (U1, U2, U3, U4 per newton of rotor i), stored with W applied:
            # c_i' W r is then a plain dot product.
            lr, kr = p.arm_m, p.yaw_moment_arm_m
            spin = p.spin_signs
            sl = _SQRT3_2 * lr
            pitch = (sl, 0.0, -sl, -sl, 0.0, sl)
            roll = (-0.5 * lr, -lr, -0.5 * lr, 0.5 * lr, lr, 0.5 * lr)
            wu = 1.0 / (s.thrust_sigma_n * s.thrust_sigma_n)
            wm = 1.0 / (s.moment_sigma_nm * s.moment_sigma_nm)
            for i in range(6):
                yaw = kr * spin[i]  # the layout's sense (PlanarHexParams.rotor_spin)
                columns[i] = (wu, wm * yaw, wm * pitch[i], wm * roll[i])
                info.append(wu + wm * (yaw * yaw + pitch[i] * pitch[i] + roll[i] * roll[i]))
            hover = p.mass_kg * p.gravity_mps2 / 6.0
            half_rho = 0.5 * p.air_density_kgpm3
            k_m = half_rho * p.area_moment_m2 * p.arm_m ** 3
            # The plant's own flattened constants (sim.planar_hex.PlanarPlantConfig): the
            # companion never imports the plant (docs/architecture.md#import-rules).
            k = (
                p.mass_kg, p.gravity_mps2,
                half_rho * p.force_coeff_z * p.area_z_m2,
                k_m * p.moment_coeff_z,
                2.0 * (math.sqrt(3.0) / 4.0) * k_m * p.moment_coeff_y,
                k_m * p.moment_coeff_x,
                p.inertia_x_kgm2, p.inertia_y_kgm2, p.inertia_z_kgm2, p.rotor_inertia_kgm2,
                p.thrust_coeff_n_per_radps2, p.arm_m, p.yaw_moment_arm_m,
            )
            thrust_coeff = p.thrust_coeff_n_per_radps2
            limits = (p.thrust_min_n, p.thrust_max_n, p.thrust_min_n)  # as sim.motors clamps
        object.__setattr__(self, "_omni", omni)
        object.__setattr__(self, "_k", k)
        object.__setattr__(self, "_columns", (columns[0], columns[1], columns[2], columns[3], columns[4],
                                              columns[5]))
        object.__setattr__(self, "_information", _six(info))
        floor_n = s.loss_floor_fraction * hover
        if isinstance(p, OmniHexParams):
            drag = 0.5 * p.air_density_kgpm3 * max(abs(p.force_coeff_x * p.area_x_m2), abs(p.force_coeff_y * p.area_y_m2),
                                                   abs(p.force_coeff_z * p.area_z_m2))
            floor_n = max(floor_n, 0.5 * drag * s.unknown_wind_mps * s.unknown_wind_mps)
        object.__setattr__(self, "_floor_n", floor_n)
        object.__setattr__(self, "_gamma_inverse", (gamma_inverse[0], gamma_inverse[1], gamma_inverse[2],
                                                    gamma_inverse[3], gamma_inverse[4], gamma_inverse[5]))
        object.__setattr__(self, "_thrust_coeff", thrust_coeff)
        object.__setattr__(self, "_speed_coeff", 1.0 / thrust_coeff)
        object.__setattr__(self, "_limits", limits)
        object.__setattr__(self, "_spin", p.spin_signs if isinstance(p, PlanarHexParams) else _ZERO6)
        object.__setattr__(self, "_lag", self._lag_for(self.control_period_s))
        object.__setattr__(self, "_gamma_force", gamma_force)
        object.__setattr__(self, "_drag_coeffs", drag_coeffs)
        object.__setattr__(self, "_wind_rate", wind_rate)

    def __reduce__(self) -> tuple[type, tuple]:
        return reduce_by_init(self)  # picklable when compiled (hexlink.pickling)

    def initial_memory(self) -> FaultMemory:
        """Memory before the first state: no sample, no evidence, no fault."""
        return FaultMemory(False, False, 0.0, (0.0, 0.0, 0.0), _ZERO7, False, _ZERO6, (_ZERO6, _ZERO6), _ZERO6,
                           _ZERO6, _ZERO6, _ZERO6, _ZERO6, _ZERO6, 0.0, 0.0, None, _ZERO3)

    def step(
        self, state: VehicleState, commanded_thrusts_n: Sequence[float], memory: FaultMemory, in_air: bool = True
    ) -> tuple[FaultMemory, RotorFault | None]:
        """Take one control period: the state seen and the six thrusts (N) commanded on it.

        ``in_air`` is False while the vehicle may touch the ground (the land detector's
        verdict): such samples are not compared and the evidence restarts. Returns the new
        memory and the latched failure (None until one is found).
        """
        if memory.fault is not None:
            return memory, memory.fault
        command = self._clamp(commanded_thrusts_n)
        usable, kinematics = self._kinematics(state)
        if not memory.started:
            # Nothing is known of the rotors yet: take them as settled on the first command
            # (a vehicle on the ground spins up before it lifts; one started in the air
            # would otherwise see a spin-up it did not have).
            speeds = rotor_speeds(command, self._speed_coeff)
            fresh = FaultMemory(True, in_air, state.time_s, state.velocity_ned_mps, kinematics, usable, speeds,
                                (speeds, speeds), command, _ZERO6, _ZERO6, _ZERO6, _ZERO6, _ZERO6, 0.0,
                                memory.peak_statistic, None, memory.wind_ned_mps)
            return fresh, None
        dt = state.time_s - memory.time_s
        period = self.control_period_s
        if abs(dt - period) <= 1e-9 * period:
            nominal_lag, slow_lag, fast_lag = self._lag
        elif dt > 0.0:
            nominal_lag, slow_lag, fast_lag = self._lag_for(dt)
        else:
            nominal_lag = slow_lag = fast_lag = (1.0, 1.0, 0.0, 0.0)  # time went back: hold the rotors
        kf = self._thrust_coeff
        previous = memory.command_n
        target = rotor_speeds(previous, self._speed_coeff)
        mean, end = rotors_over_period(memory.rotor_speed_radps, previous, target, nominal_lag, kf)
        slowrotor_speeds, fastrotor_speeds = memory.rotor_speed_band_radps
        slow, slow_end = rotors_over_period(slowrotor_speeds, previous, target, slow_lag, kf)
        fast, fast_end = rotors_over_period(fastrotor_speeds, previous, target, fast_lag, kf)
        evidence, numerators, denominators = memory.evidence_s, memory.fit_numerator, memory.fit_denominator
        fractions, drifts = _ZERO6, _ZERO6
        statistic = 0.0
        fault: RotorFault | None = None
        wind = memory.wind_ned_mps
        if not in_air:
            evidence, numerators, denominators = _ZERO6, _ZERO6, _ZERO6
        elif (memory.in_air and 0.0 < dt <= self.settings.max_period_factor * period
              and usable and memory.kinematics_usable):
            if self._omni:
                products, informations, correction = self._omni_fits(memory, state, kinematics, mean, dt)
            else:
                products, informations = self._planar_fits(memory, state, kinematics, mean, dt)
                correction = _ZERO3
            evidence, numerators, denominators, fractions, drifts, statistic, fault = self._accumulate(
                memory, products, informations, mean, slow, fast, dt, state.time_s)
            if (self._wind_rate > 0.0 and fault is None and max(max(max(max(max(
                    evidence[0], evidence[1]), evidence[2]), evidence[3]), evidence[4]), evidence[5]) <= 0.0
                    and lag_band_n(slow, fast) <= self.settings.wind_moment_gate_n):
                # The wind learns only while no rotor's evidence is gathering (a lost rotor's
                # residual, once suspected, is not explained away as wind) and while the
                # rotors' thrust does not hang on their lag (step 2).
                wind = learn_wind(wind, correction, dt, self._wind_rate, self.settings.wind_limit_mps)
        peak = statistic if statistic > memory.peak_statistic else memory.peak_statistic
        new = FaultMemory(True, in_air, state.time_s, state.velocity_ned_mps, kinematics, usable, end,
                          (slow_end, fast_end), command, evidence, numerators, denominators, fractions, drifts,
                          statistic, peak, fault, wind)
        return new, fault

    # --- one period: the loss fits, the CUSUM, the decision ---------------------------------
    # Written out rotor by rotor: the compiled build (setup.py) then keeps every float unboxed.

    def _accumulate(
        self, memory: FaultMemory, products: Six, informations: Six, mean: Six, slow: Six, fast: Six,
        dt: float, time_s: float
    ) -> tuple[Six, Six, Six, Six, Six, float, RotorFault | None]:
        """Each rotor's CUSUM on its loss fit; the alarm and E (module docstring, steps 3-5)."""
        s = self.settings
        fl = self._floor_n
        g, n, d = memory.evidence_s, memory.fit_numerator, memory.fit_denominator
        g0, n0, d0, f0, r0 = _cusum(g[0], n[0], d[0], products[0], informations[0], mean[0], slow[0], fast[0], dt, fl, s)
        g1, n1, d1, f1, r1 = _cusum(g[1], n[1], d[1], products[1], informations[1], mean[1], slow[1], fast[1], dt, fl, s)
        g2, n2, d2, f2, r2 = _cusum(g[2], n[2], d[2], products[2], informations[2], mean[2], slow[2], fast[2], dt, fl, s)
        g3, n3, d3, f3, r3 = _cusum(g[3], n[3], d[3], products[3], informations[3], mean[3], slow[3], fast[3], dt, fl, s)
        g4, n4, d4, f4, r4 = _cusum(g[4], n[4], d[4], products[4], informations[4], mean[4], slow[4], fast[4], dt, fl, s)
        g5, n5, d5, f5, r5 = _cusum(g[5], n[5], d[5], products[5], informations[5], mean[5], slow[5], fast[5], dt, fl, s)
        evidence = (g0, g1, g2, g3, g4, g5)
        numerators = (n0, n1, n2, n3, n4, n5)
        denominators = (d0, d1, d2, d3, d4, d5)
        top = max(max(max(max(max(g0, g1), g2), g3), g4), g5)
        ratio = top / s.evidence_threshold_s
        fault: RotorFault | None = None
        if ratio >= 1.0:
            # Which rotor explains the residual best: the generalised likelihood ratio of its
            # fit since its statistic left zero, N^2 / D (the residual energy the fit
            # removes). Neighbouring planar columns share part of a loss; the failed rotor's
            # own column removes the most of it.
            best, best_explained = -1, 0.0
            for i in range(6):
                numerator, denominator = numerators[i], denominators[i]
                if evidence[i] > 0.0 and numerator > 0.0 and denominator > 0.0:
                    explained = numerator * numerator / denominator
                    if explained > best_explained:
                        best, best_explained = i, explained
            if best >= 0:
                effectiveness = 1.0 - numerators[best] / denominators[best]
                effectiveness = 0.0 if effectiveness < 0.0 else 1.0 if effectiveness > 1.0 else effectiveness
                fault = RotorFault(best + 1, effectiveness, time_s, SOURCE_DETECTED)
        return (evidence, numerators, denominators, (f0, f1, f2, f3, f4, f5), (r0, r1, r2, r3, r4, r5), ratio,
                fault)

    def _planar_fits(
        self, memory: FaultMemory, state: VehicleState, kinematics: Seven, mean: Six, dt: float
    ) -> tuple[Six, Six]:
        """Per rotor, ``m_i c_i' W r`` and ``m_i^2 c_i' W c_i`` of the planar residual r."""
        m, g, drag_z, mom_z, mom_y, mom_x, ix, iy, iz, ir, kt, lr, kr = self._k
        zn0, ze0, zd0, rr0, pr0, yr0, _ = memory.kinematics
        zn1, ze1, zd1, rr1, pr1, yr1, _ = kinematics
        v0 = memory.velocity_ned_mps
        v1 = state.velocity_ned_mps
        inv_dt = 1.0 / dt
        # U1: the body z axis at the period's middle against the mean acceleration, plus the
        # drag along it (eq. 1; the air taken as still: wind moves this term by millinewtons).
        zn, ze, zd = 0.5 * (zn0 + zn1), 0.5 * (ze0 + ze1), 0.5 * (zd0 + zd1)
        an = (v1[0] - v0[0]) * inv_dt
        ae = (v1[1] - v0[1]) * inv_dt
        ad = (v1[2] - v0[2]) * inv_dt - g
        wb = 0.5 * (zn * (v0[0] + v1[0]) + ze * (v0[1] + v1[1]) + zd * (v0[2] + v1[2]))
        u1_seen = drag_z * wb * abs(wb) - m * (zn * an + ze * ae + zd * ad)
        # U2..U4: eq. 5's angular equations solved for the moments at the mean rates.
        rr, pr, yr = 0.5 * (rr0 + rr1), 0.5 * (pr0 + pr1), 0.5 * (yr0 + yr1)
        t1, t2, t3, t4, t5, t6 = mean
        k = 1.0 / kt
        s1, s2, s3, s4, s5, s6 = self._spin
        # Eq. 1's G_r: a P rotor (+k_r yaw reaction) spins about -z (sim.planar_hex.rotor_wrench).
        gr = -(s1 * _root(t1 * k) + s2 * _root(t2 * k) + s3 * _root(t3 * k)
               + s4 * _root(t4 * k) + s5 * _root(t5 * k) + s6 * _root(t6 * k))
        u2_seen = iz * (yr1 - yr0) * inv_dt - mom_z * yr * abs(yr) - rr * pr * (ix - iy)
        u3_seen = iy * (pr1 - pr0) * inv_dt - mom_y * pr * abs(pr) - yr * rr * (iz - ix) + ir * rr * gr
        u4_seen = ix * (rr1 - rr0) * inv_dt - mom_x * rr * abs(rr) - pr * yr * (iy - iz) - ir * pr * gr
        # Eq. 3 on the predicted mean thrusts, less what was seen.
        r1 = t1 + t2 + t3 + t4 + t5 + t6 - u1_seen
        r2 = kr * (s1 * t1 + s2 * t2 + s3 * t3 + s4 * t4 + s5 * t5 + s6 * t6) - u2_seen
        r3 = _SQRT3_2 * lr * (t1 - t3 - t4 + t6) - u3_seen
        r4 = lr * (0.5 * (t4 + t6 - t1 - t3) + (t5 - t2)) - u4_seen
        c1, c2, c3, c4, c5, c6 = self._columns
        w1, w2, w3, w4, w5, w6 = self._information
        products = (
            t1 * (c1[0] * r1 + c1[1] * r2 + c1[2] * r3 + c1[3] * r4),
            t2 * (c2[0] * r1 + c2[1] * r2 + c2[2] * r3 + c2[3] * r4),
            t3 * (c3[0] * r1 + c3[1] * r2 + c3[2] * r3 + c3[3] * r4),
            t4 * (c4[0] * r1 + c4[1] * r2 + c4[2] * r3 + c4[3] * r4),
            t5 * (c5[0] * r1 + c5[1] * r2 + c5[2] * r3 + c5[3] * r4),
            t6 * (c6[0] * r1 + c6[1] * r2 + c6[2] * r3 + c6[3] * r4),
        )
        informations = (t1 * t1 * w1, t2 * t2 * w2, t3 * t3 * w3, t4 * t4 * w4, t5 * t5 * w5, t6 * t6 * w6)
        return products, informations

    def _omni_fits(
        self, memory: FaultMemory, state: VehicleState, kinematics: Seven, mean: Six, dt: float
    ) -> tuple[Six, Six, tuple[float, float, float]]:
        """Per rotor, ``m_i (m_i - seen_i)`` and ``m_i^2``, with ``seen`` eq. 9's thrusts for
        the measured wrench (the thrust each rotor appears to have given); and the change of
        the wind estimate (NED, m/s) that would explain the period's residual force as drag
        (step 2)."""
        m, g, jx, jy, jz, drag_x, drag_y, drag_z = self._k
        qw0, qx0, qy0, qz0, p0, q0, r0 = memory.kinematics
        qw1, qx1, qy1, qz1, p1, q1, r1 = kinematics
        v0 = memory.velocity_ned_mps
        v1 = state.velocity_ned_mps
        inv_dt = 1.0 / dt
        fn = m * (v1[0] - v0[0]) * inv_dt
        fe = m * (v1[1] - v0[1]) * inv_dt
        fd = m * ((v1[2] - v0[2]) * inv_dt - g)
        # Into the body frame at both ends, averaged: the attitude turns within the period.
        ax, ay, az = _to_body(qw0, qx0, qy0, qz0, fn, fe, fd)
        bx, by, bz = _to_body(qw1, qx1, qy1, qz1, fn, fe, fd)
        fx, fy, fz = 0.5 * (ax + bx), 0.5 * (ay + by), 0.5 * (az + bz)
        # Less the body drag at the period's mean airspeed, through the wind learnt so far.
        wind = memory.wind_ned_mps
        un = 0.5 * (v0[0] + v1[0]) - wind[0]
        ue = 0.5 * (v0[1] + v1[1]) - wind[1]
        ud = 0.5 * (v0[2] + v1[2]) - wind[2]
        ux0, uy0, uz0 = _to_body(qw0, qx0, qy0, qz0, un, ue, ud)
        ux1, uy1, uz1 = _to_body(qw1, qx1, qy1, qz1, un, ue, ud)
        ux, uy, uz = 0.5 * (ux0 + ux1), 0.5 * (uy0 + uy1), 0.5 * (uz0 + uz1)
        speed = math.sqrt(ux * ux + uy * uy + uz * uz)
        fx -= drag_x * speed * ux
        fy -= drag_y * speed * uy
        fz -= drag_z * speed * uz
        # Eq. 13 solved for the torque, at the mean rates.
        p, q, r = 0.5 * (p0 + p1), 0.5 * (q0 + q1), 0.5 * (r0 + r1)
        hx, hy, hz = jx * p, jy * q, jz * r
        tx = jx * (p1 - p0) * inv_dt + (q * hz - r * hy)
        ty = jy * (q1 - q0) * inv_dt + (r * hx - p * hz)
        tz = jz * (r1 - r0) * inv_dt + (p * hy - q * hx)
        g1, g2, g3, g4, g5, g6 = self._gamma_inverse
        t1, t2, t3, t4, t5, t6 = mean
        r1 = t1 - _dot6(g1, fx, fy, fz, tx, ty, tz)
        r2 = t2 - _dot6(g2, fx, fy, fz, tx, ty, tz)
        r3 = t3 - _dot6(g3, fx, fy, fz, tx, ty, tz)
        r4 = t4 - _dot6(g4, fx, fy, fz, tx, ty, tz)
        r5 = t5 - _dot6(g5, fx, fy, fz, tx, ty, tz)
        r6 = t6 - _dot6(g6, fx, fy, fz, tx, ty, tz)
        products = (t1 * r1, t2 * r2, t3 * r3, t4 * r4, t5 * r5, t6 * r6)
        correction = _ZERO3
        # A drag is a force alone, which eq. 9 gives to the two rotors of a pair alike; what
        # a pair's rotors differ by is a moment, a rotor's signature that no wind makes: the
        # wind learns only from residuals without one (step 2).
        moment = 0.5 * max(max(abs(r1 - r2), abs(r3 - r4)), abs(r5 - r6))
        if self._wind_rate > 0.0 and moment <= self.settings.wind_moment_gate_n:
            correction = wind_correction(self._gamma_force, self._drag_coeffs, fx, fy, fz, ux, uy, uz, speed, mean,
                                         qw0, qx0, qy0, qz0, qw1, qx1, qy1, qz1)
        return products, (t1 * t1, t2 * t2, t3 * t3, t4 * t4, t5 * t5, t6 * t6), correction

    # --- the rotors ------------------------------------------------------------------------

    def _lag_for(self, dt_s: float) -> tuple[LagFactors, LagFactors, LagFactors]:
        """The lag factors over ``dt_s`` of the nominal, the slowest and the fastest rotor."""
        tau = self.motor_time_constant_s
        factor = self.settings.motor_time_constant_factor
        return lag_factors(dt_s, tau), lag_factors(dt_s, tau * factor), lag_factors(dt_s, tau / factor)

    def _clamp(self, thrusts: Sequence[float]) -> Six:
        """The commands as the rotors can give them (the plants clamp the same way)."""
        if len(thrusts) != 6:
            raise ValueError(f"six commanded thrusts are needed, not {len(thrusts)}")
        lo, hi, nan_value = self._limits
        return (
            _limit(float(thrusts[0]), lo, hi, nan_value), _limit(float(thrusts[1]), lo, hi, nan_value),
            _limit(float(thrusts[2]), lo, hi, nan_value), _limit(float(thrusts[3]), lo, hi, nan_value),
            _limit(float(thrusts[4]), lo, hi, nan_value), _limit(float(thrusts[5]), lo, hi, nan_value),
        )

    def _kinematics(self, state: VehicleState) -> tuple[bool, Seven]:
        """What the measurement needs of one state's attitude (FaultMemory.kinematics), and
        whether it is usable (finite, and a planar attitude away from the Euler angles'
        singularity; all zero when not)."""
        w, x, y, z = state.quaternion
        p, q, r = state.body_rates_radps
        v = state.velocity_ned_mps
        if not (_finite(w + x + y + z) and _finite(p + q + r) and _finite(v[0] + v[1] + v[2])):
            return False, _ZERO7
        if self._omni:
            return True, (w, x, y, z, p, q, r)
        sin_pitch = 2.0 * (w * y - z * x)
        cos_pitch_sq = 1.0 - sin_pitch * sin_pitch
        if cos_pitch_sq < 0.0025:  # pitch within 3 deg of +-90 deg: the Euler rates blow up
            return False, _ZERO7
        cp = math.sqrt(cos_pitch_sq)
        sr = 2.0 * (w * x + y * z) / cp
        cr = (1.0 - 2.0 * (x * x + y * y)) / cp
        # ZYX Euler rates from body rates, as hexlink.geometry.body_rates_to_euler_rates.
        head = q * sr + r * cr
        roll_rate = p + head * sin_pitch / cp
        pitch_rate = q * cr - r * sr
        yaw_rate = head / cp
        zn = 2.0 * (x * z + w * y)
        ze = 2.0 * (y * z - w * x)
        zd = 1.0 - 2.0 * (x * x + y * y)
        return True, (zn, ze, zd, roll_rate, pitch_rate, yaw_rate, 0.0)


def _six(values: Sequence[float]) -> Six:
    return values[0], values[1], values[2], values[3], values[4], values[5]


def _limit(value: float, lo: float, hi: float, nan_value: float) -> float:
    if math.isnan(value):
        return nan_value
    return lo if value < lo else hi if value > hi else value


def _root(x: float) -> float:
    return math.sqrt(x) if x > 0.0 else 0.0


def _cusum(
    g: float, numerator: float, denominator: float, product: float, info: float, mean: float, slow: float,
    fast: float, dt: float, floor: float, s: DetectorSettings
) -> tuple[float, float, float, float, float]:
    """One rotor's period (module docstring, steps 3-4): its statistic, fit sums, the loss
    that counted and the drift it had to exceed, from its fit ``product / info``, its
    predicted mean thrust and the lag band's (N)."""
    if product > s.max_fraction * info:
        product = s.max_fraction * info
    elif product < s.min_fraction * info:
        product = s.min_fraction * info
    if not (info > 0.0 and mean != 0.0):
        return (0.0, 0.0, 0.0, 0.0, 1.0) if g <= 0.0 else (g, numerator, denominator, 0.0, 1.0)
    fraction = product / info
    # Less what a slower or a faster rotor would have given less (or more).
    sign = 1.0 if mean > 0.0 else -1.0
    a, b, c = sign * mean, sign * slow, sign * fast
    # min(a, b, c) and max(a, b, c) as two-argument calls: the same value, and the compiled
    # build makes those comparisons (it boxes three floats for a call through Python).
    short = (a - min(min(a, b), c)) / a
    extra = (max(max(a, b), c) - a) / a
    if fraction > short:
        fraction -= short
    elif fraction < -extra:
        fraction += extra
    else:
        fraction = 0.0
    # A loss must exceed the relative drift and, in newtons, the absolute floor.
    drift = s.drift_fraction + floor / a
    g += dt * (fraction - drift)
    if g > 0.0:
        return g, numerator + product, denominator + info, fraction, drift
    # Back at zero: a later rise is a new change, with its own onset.
    return 0.0, 0.0, 0.0, fraction, drift
