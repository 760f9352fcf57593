"""The rotor-failure detector's thresholds (:class:`DetectorSettings`), checked when made.

What each threshold means in the method is in :mod:`hexlink.control.fault_detection`'s
docstring (its steps 3-5); the values are bounded by tests/test_fault_detection.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hexlink.pickling import reduce_by_init

__all__ = ["DetectorSettings"]


@dataclass(frozen=True)
class DetectorSettings:
    """The detector's thresholds (the defaults: tests/test_fault_detection.py bounds their
    delays and false-alarm margins; ``python tests/fault_harness.py`` prints them).

    Attributes
    ----------
    drift_fraction : an apparent loss of a rotor's thrust (fraction of its command) that is
        not evidence: model error that scales with thrust (a mass 10 % off shows as a loss
        of about 9 % on every loaded rotor; the flights of the tests, every disturbance and
        mismatch included, never showed more than 11 % over 20 ms, at lift-off)
    loss_floor_fraction : an apparent loss smaller than this fraction of a hover rotor's
        thrust (planar m g / 6, omni m g / 2; in newtons, 0.1 N and 0.025 N) is not evidence
        either, whatever the rotor's thrust: model error that does not scale with it
    evidence_threshold_s : CUSUM threshold, seconds times the fraction in excess of the drift
        (a stopped rotor carrying its share: 4 periods, 16 ms at 250 Hz; half-failed: 36 ms)
    motor_time_constant_factor : the rotors' real time constant is believed to be within
        this factor of ``motor_time_constant_s`` (2: from half to twice)
    max_fraction, min_fraction : one period's fit is clipped to this range before it counts
        (a single bad sample cannot raise an alarm)
    thrust_sigma_n, moment_sigma_nm : planar weights of the residual's total thrust (N) and
        moments (N m): the model error each channel is expected to carry
    max_period_factor : two states further apart than this many control periods are not
        compared (a gap: the commands in between are unknown)
    unknown_wind_mps : omni: the wind the companion cannot see but must not take for a lost
        rotor. Its body drag (the model's coefficients, 1/2 rho C A V^2, half on each rotor of
        the pair along it) joins the floor: 1.08 N per rotor at 15 m/s (moderate turbulence's
        gusts, sigma about 3 m/s at 10 m, on a 5 m/s wind; at 10 m/s such gusts were taken
        for a lost rotor 3 in a vertical descent), where a stopped lifting rotor shows 2.45 N
        (the five-rotor matrix detects 4-16 ms later than at 10 m/s). The planar airframe's
        rotors all lift, its drag is along body z and small (0.5 rho C A_z V^2 = 0.42 N at
        10 m/s over six rotors), so its floor stays.
    wind_time_constant_s : omni: the time constant of the detector's wind estimate (the drag
        model inverted on the residual force, fault_detection step 2; 0: no estimate, the air
        taken as still). 0.5 s: moderate turbulence's horizontal gusts (L_u / V, about 5 s at
        10 m) are followed to about a third of their sigma (a first-order filter of an
        exponentially correlated gust: error variance T / (T + T_u)), well inside the
        allowance at 26 m/s; a stopped rotor shows its moment (``wind_moment_gate_n``) and
        then its evidence within a few periods, each of which could move the estimate by
        under 1 % of the loss
    wind_moment_gate_n : omni: the estimate learns only from a period whose residual has no
        moment beyond this, in newtons per rotor of a pair (half the difference of the two
        rotors' apparent losses; a drag, a force alone, loads both alike). 0.1 N: what a
        rotor carrying 0.2 N leaves when it stops; the flights of the tests show up to 0.01 N
        on the truth, 0.04 N with the plant 10 % heavier and 20 % more inertia, 0.1 N on the
        navigation filter's rates (default sensors). Without it the estimate took part of
        the slowly growing loss of an omni rotor 5 in the failure matrix for wind, and found
        it 16-20 ms later
    wind_limit_mps : omni: the largest wind the estimate may reach (m/s): a model error the
        drag cannot explain (a wrong mass at hover) must not grow into a wind that the drag
        model would then multiply by the airspeed in fast flight
    """

    drift_fraction: float = 0.2
    evidence_threshold_s: float = 0.01
    loss_floor_fraction: float = 0.01
    unknown_wind_mps: float = 15.0
    wind_time_constant_s: float = 0.5
    wind_moment_gate_n: float = 0.1
    wind_limit_mps: float = 20.0
    motor_time_constant_factor: float = 2.0
    max_fraction: float = 1.5
    min_fraction: float = -1.0
    thrust_sigma_n: float = 0.5
    moment_sigma_nm: float = 0.05
    max_period_factor: float = 1.5

    def __post_init__(self) -> None:
        positive = {
            "evidence_threshold_s": self.evidence_threshold_s,
            "thrust_sigma_n": self.thrust_sigma_n,
            "moment_sigma_nm": self.moment_sigma_nm,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive number, not {value!r}")
        if not (math.isfinite(self.loss_floor_fraction) and self.loss_floor_fraction >= 0.0):
            raise ValueError(f"loss_floor_fraction must be 0 or more, not {self.loss_floor_fraction!r}")
        if not (math.isfinite(self.unknown_wind_mps) and self.unknown_wind_mps >= 0.0):
            raise ValueError(f"unknown_wind_mps must be 0 or more, not {self.unknown_wind_mps!r}")
        if not (math.isfinite(self.wind_time_constant_s) and self.wind_time_constant_s >= 0.0):
            raise ValueError(f"wind_time_constant_s must be 0 or more, not {self.wind_time_constant_s!r}")
        if not (math.isfinite(self.wind_moment_gate_n) and self.wind_moment_gate_n >= 0.0):
            raise ValueError(f"wind_moment_gate_n must be 0 or more, not {self.wind_moment_gate_n!r}")
        if not (math.isfinite(self.wind_limit_mps) and self.wind_limit_mps >= 0.0):
            raise ValueError(f"wind_limit_mps must be 0 or more, not {self.wind_limit_mps!r}")
        if not (math.isfinite(self.drift_fraction) and 0.0 <= self.drift_fraction < 1.0):
            raise ValueError(f"drift_fraction must be at least 0 and below 1, not {self.drift_fraction!r}")
        if not (math.isfinite(self.motor_time_constant_factor) and self.motor_time_constant_factor >= 1.0):
            raise ValueError(f"motor_time_constant_factor must be 1 or more, not {self.motor_time_constant_factor!r}")
        if not (math.isfinite(self.min_fraction) and self.min_fraction <= 0.0):
            raise ValueError(f"min_fraction must be 0 or less, not {self.min_fraction!r}")
        if not (math.isfinite(self.max_fraction) and self.max_fraction > self.drift_fraction):
            raise ValueError(f"max_fraction must be above drift_fraction, not {self.max_fraction!r}")
        if not (math.isfinite(self.max_period_factor) and self.max_period_factor >= 1.0):
            raise ValueError(f"max_period_factor must be 1 or more, not {self.max_period_factor!r}")

    def __reduce__(self) -> tuple[type, tuple]:
        return reduce_by_init(self)  # picklable when compiled (hexlink.pickling)
