"""What the rotor-failure detector finds and what it keeps between steps (issue 12, item 3).

:class:`RotorFault` is the detector's verdict (or a failure the companion was told of);
:class:`FaultMemory` is :class:`hexlink.control.fault_detection.FaultDetector`'s memory, a
value like every controller memory: made once per control period, never written after.

Why a class and not a NamedTuple: a memory is made every control period, and compiled
(setup.py) a final class with fixed-size float tuples as attributes keeps its seventy floats
unboxed in one object, where a NamedTuple is a Python-level constructor over seventy boxed
floats and a dozen tuples (about a microsecond a step, a tenth of the detector's cost).
Reading an attribute from Python gives the tuples as before.
"""

from __future__ import annotations

from typing import Any, Final, NamedTuple, final

__all__ = ["SOURCE_DETECTED", "SOURCE_REPORTED", "FaultMemory", "RotorFault"]

SOURCE_DETECTED = "detected"
"""RotorFault.source of a failure the detector found."""
SOURCE_REPORTED = "reported"
"""RotorFault.source of a failure the companion was told of (MAV_CMD_INJECT_FAILURE)."""

Six = tuple[float, float, float, float, float, float]
Seven = tuple[float, float, float, float, float, float, float]


class RotorFault(NamedTuple):
    """A rotor that lost effectiveness.

    Fields
    ------
    rotor : 1..6, the airframe's rotor numbering (motor i of eq. 34; rotor i of eq. 8)
    effectiveness : fraction of its commanded thrust the rotor still gives, 0..1 (0: stopped)
    time_s : plant time (s) of the state at which the failure was detected (``detected``),
        or from which it holds (``reported``)
    source : ``"detected"`` (the detector) or ``"reported"`` (an injected failure passed on)
    """

    rotor: int
    effectiveness: float
    time_s: float
    source: str


@final
class FaultMemory:
    """What :class:`~hexlink.control.fault_detection.FaultDetector` keeps between steps.

    Attributes
    ----------
    started : a state has been seen
    in_air : the previous state was taken in the air
    time_s : plant time of the previous state, s
    velocity_ned_mps : its NED velocity, m/s
    kinematics : what the measurement needs of its attitude (planar: the body z axis in NED
        and the ZYX Euler rates, then 0.0; omni: the quaternion and the body rates)
    kinematics_usable : False when that attitude was unusable (not finite, or planar near
        the Euler angles' singularity); ``kinematics`` is then all zero
    rotor_speed_radps : the rotors' signed speeds the model believes at ``time_s``, rad/s
    rotor_speed_band_radps : the same with the slowest and with the fastest lag believable
    command_n : the thrusts commanded from ``time_s`` on, clamped to the model's limits, N
    evidence_s : per rotor, the CUSUM statistic, s of fully weighted evidence
    fit_numerator, fit_denominator : per rotor, the sums of the least-squares fit of rho
        since its statistic last left zero
    loss_fraction : per rotor, the last period's apparent loss rho as it counted (clipped,
        less the lag band; 0 where the rotor was asked for nothing): for logs and plots
    loss_drift : per rotor, the apparent loss that period had to exceed to count as evidence
        (``drift_fraction`` plus the floor over the rotor's thrust)
    statistic : the largest ``evidence_s`` over the threshold now (1: alarm)
    peak_statistic : the largest ``statistic`` since the detector's ``initial_memory``
    fault : the latched failure, or None
    wind_ned_mps : omni: the wind the detector has learnt from the residual force (NED, m/s;
        :mod:`hexlink.control.fault_detection`, step 2), held while a fault is suspected;
        planar: always zero

    Equal memories compare equal; a memory pickles and copies (by its constructor's
    arguments).
    """

    __slots__ = ("command_n", "evidence_s", "fault", "fit_denominator", "fit_numerator", "in_air", "kinematics",
                 "kinematics_usable", "loss_drift", "loss_fraction", "peak_statistic", "rotor_speed_band_radps",
                 "rotor_speed_radps", "started", "statistic", "time_s", "velocity_ned_mps", "wind_ned_mps")

    def __init__(
        self, started: bool, in_air: bool, time_s: float, velocity_ned_mps: tuple[float, float, float],
        kinematics: Seven, kinematics_usable: bool, rotor_speed_radps: Six, rotor_speed_band_radps: tuple[Six, Six],
        command_n: Six, evidence_s: Six, fit_numerator: Six, fit_denominator: Six, loss_fraction: Six,
        loss_drift: Six, statistic: float, peak_statistic: float, fault: RotorFault | None,
        wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None:
        self.started: Final = started
        self.in_air: Final = in_air
        self.time_s: Final = time_s
        self.velocity_ned_mps: Final = velocity_ned_mps
        self.kinematics: Final = kinematics
        self.kinematics_usable: Final = kinematics_usable
        self.rotor_speed_radps: Final = rotor_speed_radps
        self.rotor_speed_band_radps: Final = rotor_speed_band_radps
        self.command_n: Final = command_n
        self.evidence_s: Final = evidence_s
        self.fit_numerator: Final = fit_numerator
        self.fit_denominator: Final = fit_denominator
        self.loss_fraction: Final = loss_fraction
        self.loss_drift: Final = loss_drift
        self.statistic: Final = statistic
        self.peak_statistic: Final = peak_statistic
        self.fault: Final = fault
        self.wind_ned_mps: Final = wind_ned_mps

    def _fields(self) -> tuple[Any, ...]:
        return (self.started, self.in_air, self.time_s, self.velocity_ned_mps, self.kinematics,
                self.kinematics_usable, self.rotor_speed_radps, self.rotor_speed_band_radps, self.command_n,
                self.evidence_s, self.fit_numerator, self.fit_denominator, self.loss_fraction, self.loss_drift,
                self.statistic, self.peak_statistic, self.fault, self.wind_ned_mps)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, FaultMemory) and self._fields() == other._fields()

    def __hash__(self) -> int:
        return hash(self._fields())

    def __repr__(self) -> str:
        return f"FaultMemory{self._fields()!r}"

    def __reduce__(self) -> tuple[type, tuple[Any, ...]]:
        return FaultMemory, self._fields()
