"""The planar hexrotor's full controller: a trajectory loop, the backstepping locomotion
loop and the saturating mixer, composed into one pure step.

Three guidance loops exist: ``lelkov`` (seed 000's trajectory loop, eqs. 6-7), ``path``
(ours, a path-following loop) and ``stabilize`` (no trajectory loop: the locomotion loop
driven straight at each waypoint, the baseline seed 000 compares with on test 1,
:mod:`hexlink.control.stabilize`). All feed the same locomotion loop (eqs. 8-33) and mixer
(eqs. 34-35).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import NamedTuple

from hexlink.airframe import PlanarHexParams
from hexlink.control import path as path_loop
from hexlink.control import stabilize as stabilize_loop
from hexlink.control import trajectory as lelkov_loop
from hexlink.control.backstepping import (
    LocomotionConstants,
    LocomotionGains,
    LocomotionMemory,
    VelocityCommand,
    initial_locomotion_memory,
    locomotion_constants,
    locomotion_values,
)
from hexlink.control.fault_allocation import FaultAllocator, achieved_wrench
from hexlink.control.fault_detection import FaultDetector
from hexlink.control.fault_tolerance import (
    MODE_SPINNING,
    FaultResponse,
    FaultSupervision,
    initial_supervision,
    supervise,
)
from hexlink.control.fault_tolerance import report as report_failure
from hexlink.control.mixer import MixerRows, desaturate, mixer_matrix
from hexlink.control.route import Route
from hexlink.control.spinning import SpinConstants, lagged_moments, spin_constants, spinning_moments
from hexlink.pickling import reduce_by_init
from hexlink.state import VehicleState

__all__ = ["PlanarController", "PlanarMemory", "PlanarStepInfo"]


class PlanarMemory(NamedTuple):
    guidance: lelkov_loop.GuidanceMemory | path_loop.PathMemory  # by controller name
    locomotion: LocomotionMemory
    rotor_balance_radps: float  # G_r of eq. 1 for the thrusts last commanded
    fault: FaultSupervision  # a rotor failure: detected, reported, and the response (fault_tolerance)
    # Spinning after a failure (hexlink.control.spinning): the pitch and roll moments (N m) the
    # rotors deliver, as the model believes (the allocated ones through the rotor lag).
    spin_moments_nm: tuple[float, float] = (0.0, 0.0)


class PlanarStepInfo(NamedTuple):
    """Diagnostics of one step, for logs, plots and progress."""

    command: VelocityCommand
    u: tuple[float, float, float, float]
    roll_d: float
    pitch_d: float
    target_index: int
    done: bool
    fault_response: FaultResponse | None = None  # a known rotor failure and what is done about it
    fault_new: bool = False  # the response was decided at this step


@dataclass(frozen=True)
class PlanarController:
    """A pure controller: ``step(state, memory) -> (thrusts_n, memory, info)``.

    ``model`` is what the controller believes about the airframe; the plant may differ.
    ``name`` is ``lelkov``, ``path`` or ``stabilize`` (the guidance loop); the registry
    (:mod:`hexlink.controllers`) lists and checks the names, this law only reads them.
    """

    name: str
    model: PlanarHexParams
    route: Route
    control_period_s: float = 1.0 / 250.0
    locomotion_gains: LocomotionGains = field(default_factory=LocomotionGains)
    lelkov_gains: lelkov_loop.LelkovGains = field(default_factory=lelkov_loop.LelkovGains)
    path_gains: path_loop.PathGains = field(default_factory=path_loop.PathGains)
    detect_failures: bool = True  # run the rotor-failure detector (hexlink.control.fault_detection)
    # Derived from the fields above once, in __post_init__ (the step runs at 250 Hz).
    _path_plan: path_loop.PathPlan = field(init=False, repr=False, compare=False)
    _mixer_rows: MixerRows = field(init=False, repr=False, compare=False)
    _spin_signs: tuple[float, float, float, float, float, float] = field(init=False, repr=False, compare=False)
    _constants: LocomotionConstants = field(init=False, repr=False, compare=False)
    _detector: FaultDetector | None = field(init=False, repr=False, compare=False)
    _fault_allocator: FaultAllocator = field(init=False, repr=False, compare=False)
    _fault_constants: LocomotionConstants = field(init=False, repr=False, compare=False)
    _stabilize: bool = field(init=False, repr=False, compare=False)
    _spin_constants: SpinConstants = field(init=False, repr=False, compare=False)
    _spin_gain: float = field(init=False, repr=False, compare=False)
    # The model's thrust limits and coefficient (N, N/(rad/s)^2): read every step, and the
    # airframe's dataclass is not compiled (each attribute read would go through Python).
    _thrust_limits: tuple[float, float, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        plan = path_loop.make_path_plan(self.route, self.path_gains, self.locomotion_gains,
                                        self.model.motor_time_constant_s)
        object.__setattr__(self, "_path_plan", plan)
        object.__setattr__(self, "_mixer_rows", mixer_matrix(self.model))
        object.__setattr__(self, "_spin_signs", self.model.spin_signs)
        object.__setattr__(self, "_constants", locomotion_constants(self.locomotion_gains, self.model))
        detector = (FaultDetector(self.model, self.control_period_s, self.model.motor_time_constant_s)
                    if self.detect_failures else None)
        object.__setattr__(self, "_detector", detector)
        object.__setattr__(self, "_fault_allocator", FaultAllocator(self.model))
        object.__setattr__(self, "_fault_constants",
                           locomotion_constants(recovery_gains(self.locomotion_gains), self.model))
        object.__setattr__(self, "_stabilize", self.name == "stabilize")
        m = self.model
        tau = m.motor_time_constant_s
        object.__setattr__(self, "_spin_constants", spin_constants(
            m.inertia_x_kgm2, m.inertia_y_kgm2, m.inertia_z_kgm2, m.rotor_inertia_kgm2, tau))
        object.__setattr__(self, "_spin_gain", 1.0 - math.exp(-self.control_period_s / tau) if tau > 0.0 else 1.0)
        object.__setattr__(self, "_thrust_limits", (m.thrust_min_n, m.thrust_max_n, m.thrust_coeff_n_per_radps2))

    def initial_memory(self, state: VehicleState, known_failure: FaultResponse | None = None) -> PlanarMemory:
        """Memory for a plan starting at ``state``; ``known_failure``: the response to a rotor
        failure an earlier plan's controller knew (:func:`hexlink.control.fault_tolerance.carry`)."""
        guidance: lelkov_loop.GuidanceMemory | path_loop.PathMemory
        if self.name == "lelkov":
            guidance = lelkov_loop.initial_guidance_memory(self.route, state)
        elif self._stabilize:
            guidance = stabilize_loop.initial_stabilize_memory(self.route, state)
        else:
            guidance = path_loop.initial_path_memory(self.route, state)
        return PlanarMemory(guidance, initial_locomotion_memory(), 0.0,
                            initial_supervision(self._detector, known_failure))

    def report_failure(self, memory: PlanarMemory, rotor: int, effectiveness: float, time_s: float) -> PlanarMemory:
        """A rotor failure the companion was told of (MAV_CMD_INJECT_FAILURE): known from now."""
        return memory._replace(fault=report_failure(self.model, memory.fault, rotor, effectiveness, time_s))

    def step(
        self, state: VehicleState, memory: PlanarMemory, disturbance=None
    ) -> tuple[list[float], PlanarMemory, PlanarStepInfo]:
        """One control period: thrusts (N) for motors 1..6, the new memory, diagnostics.

        ``disturbance`` (seed 000 test 5) perturbs the trajectory loop's outputs before the
        locomotion loop sees them: ``cmd * (1 + bias) + noise`` per channel.
        """
        dt = self.control_period_s
        guidance = memory.guidance  # initial_memory chose its type by self.name
        response = memory.fault.response
        guided = state
        if response is not None and response.mode == MODE_SPINNING:
            # Spinning, the vehicle cannot fly anywhere but down (hexlink.control.spinning):
            # its guidance sees it above the plan's last vertex, so a drift it cannot take
            # back does not hold the descent (the path loop waits for a vehicle behind).
            last = self.route.vertices[-1]
            guided = state._replace(position_ned_m=(last[0], last[1], state.position_ned_m[2]))
        # The target vertex and done are read in each branch, where the memory's type is known.
        if isinstance(guidance, path_loop.PathMemory):
            command, path_memory = path_loop.path_guidance_step(guided, self._path_plan, guidance, dt)
            guidance, vertex, done = path_memory, path_memory.vertex, path_memory.done
        else:
            if self._stabilize:
                command, lelkov_memory = stabilize_loop.stabilize_guidance_step(guided, self.route, guidance,
                                                                                self.lelkov_gains)
            else:
                command, lelkov_memory = lelkov_loop.lelkov_guidance_step(guided, self.route, guidance,
                                                                          self.lelkov_gains, dt)
            guidance, vertex, done = lelkov_memory, lelkov_memory.vertex, lelkov_memory.done
        if disturbance is not None:
            command = _disturb(command, disturbance, dt)
        # After a rotor failure the attitude loop stiffens (recovery_gains): the paper's
        # settles in seconds, while a lost rotor tips this airframe in a tenth of one.
        constants = self._constants if memory.fault.response is None else self._fault_constants
        out, loco = locomotion_values(state, command, memory.locomotion, constants, dt, memory.rotor_balance_radps)
        u1, u2, u3, u4, roll_d, pitch_d = out
        model = self.model
        spin = memory.spin_moments_nm
        thrust_min, thrust_max, thrust_coeff = self._thrust_limits
        if response is None:
            thrusts = desaturate(u1, u2, u3, u4, self._mixer_rows, thrust_min, thrust_max)
        else:
            effectiveness = response.effectiveness_at(state.time_s, model.motor_time_constant_s)
            if response.mode == MODE_SPINNING:
                # No still heading is left: pitch and roll held whatever the heading does, the
                # spin slowed as far as the rotors left allow (hexlink.control.spinning).
                u3, u4, yaw_rate = spinning_moments(state, pitch_d, roll_d, spin, memory.rotor_balance_radps,
                                                    self._spin_constants)
                u2 = -model.inertia_z_kgm2 * SPIN_BRAKE_PER_S * yaw_rate
            # Re-allocated over the rotors left, the heading given up first (fault_allocation).
            thrusts = self._fault_allocator.allocate(u1, u2, u3, u4, effectiveness)
            if response.mode == MODE_SPINNING:
                _, _, got3, got4 = achieved_wrench(thrusts, effectiveness, model)
                spin = lagged_moments(spin, got3, got4, self._spin_gain)
        balance = _rotor_balance(thrusts, thrust_coeff, self._spin_signs)
        fault, announce = supervise(model, self._detector, memory.fault, state, thrusts,
                                    self.route.vertices[vertex][2])
        info = PlanarStepInfo(command, (u1, u2, u3, u4), roll_d, pitch_d, vertex, done, fault.response, announce)
        return thrusts, PlanarMemory(guidance, loco, balance, fault, spin), info

    def __reduce__(self) -> tuple[type, tuple]:
        return reduce_by_init(self)  # picklable when compiled (hexlink.pickling)


SPIN_BRAKE_PER_S = 2.0
"""Spinning (:data:`hexlink.control.fault_tolerance.MODE_SPINNING`): the heading moment asked
for is ``-I_z`` times this times the heading rate, last in the allocation's priorities; the
rotors left give the nearest they can (a spin that cannot be stopped is slowed the most)."""

RECOVERY_ATTITUDE_GAIN = 12.0
"""k9..k12 after a rotor failure (eq. 32: e'' + (k + k') e' + (1 + k k') e = 0, so about
8 rad/s, damping 1, against the paper's 2.3 rad/s): fast enough to catch the tumble that
the seconds of a lost rotor's moment start on a 0.02 kg m^2 airframe, slow enough for the
rotors' lag (phase 22 deg at 8 rad/s with 0.05 s)."""


def recovery_gains(gains: LocomotionGains) -> LocomotionGains:
    """The locomotion gains flown after a rotor failure: the attitude loop's (k9..k12) at
    :data:`RECOVERY_ATTITUDE_GAIN`, the velocity loops as they are."""
    k = RECOVERY_ATTITUDE_GAIN
    return dataclasses.replace(gains, k9=max(gains.k9, k), k10=max(gains.k10, k),
                               k11=max(gains.k11, k), k12=max(gains.k12, k))


def _rotor_balance(thrusts: list[float], thrust_coeff: float,
                   signs: tuple[float, float, float, float, float, float]) -> float:
    """G_r of eq. 1 (rad/s) for the commanded thrusts: the rotors' net spin, a ``P`` rotor
    (``signs`` +1.0, the seed's odd rotors) counting negative, as the plant's
    (``sim.planar_hex.rotor_wrench``); exact sign flips, so PNPNPN is bit for bit as before."""
    t1, t2, t3, t4, t5, t6 = thrusts
    s1, s2, s3, s4, s5, s6 = signs
    k = 1.0 / thrust_coeff
    return (
        -s1 * math.sqrt(t1 * k) - s2 * math.sqrt(t2 * k) - s3 * math.sqrt(t3 * k)
        - s4 * math.sqrt(t4 * k) - s5 * math.sqrt(t5 * k) - s6 * math.sqrt(t6 * k)
    )


def _disturb(command: VelocityCommand, disturbance, dt_s: float) -> VelocityCommand:
    b, n = disturbance.bias, disturbance.noise
    v = command.velocity_ned_mps
    noisy_v = tuple(vi * (1.0 + bi) + ni for vi, bi, ni in zip(v, b[:3], n[:3]))
    rate_error = command.yaw_rate_radps * b[3] + n[3]
    # The rate error also moves this step's heading reference by what it integrates to.
    return VelocityCommand(noisy_v, command.yaw_rad + rate_error * dt_s, command.yaw_rate_radps + rate_error)
