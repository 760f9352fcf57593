"""What the rotors give over one control period of held command, through their lag.

The rotor model of issue 12 item 1: each rotor's speed follows its command's speed through a
first-order lag (time constant tau; 0 = the ideal rotor), thrust follows speed as
``f = k_f w |w|`` (the omni rotors reverse through zero). The command is held over a period,
so the lag is integrated exactly over it, and the rotors' *mean* thrust over the period is
what the change of state over that period reflects: the rotor-failure detector's prediction
(:mod:`hexlink.control.fault_detection`, step 1). Plain floats, compiled with mypyc.
"""

from __future__ import annotations

import math

__all__ = ["LagFactors", "Six", "lag_factors", "rotor_over_period", "rotor_speed", "rotor_speeds",
           "rotors_over_period"]

Six = tuple[float, float, float, float, float, float]
# Lag factors over one period of one time constant: (half, end, b1, b2), see lag_factors.
LagFactors = tuple[float, float, float, float]

def lag_factors(dt_s: float, tau_s: float) -> LagFactors:
    """A first-order lag over a period ``dt_s`` of held command: ``(half, end, b1, b2)``.

    With ``w(t) = c + d exp(-t / tau)``: the speed half way is ``c + d half``, at the end
    ``c + d end``, and the mean of ``w^2`` over the period is ``c^2 + 2 c d b1 + d^2 b2``
    (b1, b2: the means of ``exp(-t / tau)`` and ``exp(-2 t / tau)``). All zero for tau = 0.
    """
    if tau_s <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    end = math.exp(-dt_s / tau_s)
    b1 = tau_s / dt_s * (1.0 - end)
    b2 = 0.5 * tau_s / dt_s * (1.0 - end * end)
    return math.exp(-0.5 * dt_s / tau_s), end, b1, b2
def rotor_speed(thrust: float, inverse_coeff: float) -> float:
    """Signed rotor speed (rad/s) that gives ``thrust`` (N): ``f = k_f w |w|``."""
    w = math.sqrt(abs(thrust) * inverse_coeff)
    return w if thrust >= 0.0 else -w
def rotor_speeds(thrusts: Six, inverse_coeff: float) -> Six:
    return (rotor_speed(thrusts[0], inverse_coeff), rotor_speed(thrusts[1], inverse_coeff), rotor_speed(thrusts[2], inverse_coeff),
            rotor_speed(thrusts[3], inverse_coeff), rotor_speed(thrusts[4], inverse_coeff), rotor_speed(thrusts[5], inverse_coeff))
def rotor_over_period(w0: float, wc: float, lag: LagFactors, kf: float) -> tuple[float, float]:
    """One rotor over a period of held command speed ``wc`` from speed ``w0`` (rad/s): its
    mean thrust (N) over the period and its speed at the end.

    The speed is ``w(t) = wc + (w0 - wc) exp(-t / tau)``. While it keeps its sign the mean of
    ``k_f w |w|`` is exact (:func:`lag_factors`); a reversible rotor passing through zero
    within the period takes Simpson's rule on its start, middle and end.
    """
    half, end, b1, b2 = lag
    d = w0 - wc
    w1 = wc + d * end
    if w0 * wc >= 0.0:
        square = wc * wc + 2.0 * wc * d * b1 + d * d * b2
        return (kf * square if wc + w0 >= 0.0 else -kf * square), w1
    wm = wc + d * half
    return kf * (w0 * abs(w0) + 4.0 * wm * abs(wm) + w1 * abs(w1)) / 6.0, w1
def rotors_over_period(speeds: Six, command: Six, target: Six, lag: LagFactors, kf: float) -> tuple[Six, Six]:
    """The six rotors over one period of held ``command`` (N; ``target`` its speeds) from
    ``speeds`` (rad/s): their mean thrusts (N) and their speeds at its end."""
    if lag[1] <= 0.0:
        return command, target  # no lag: the rotors are at their command at once
    m0, e0 = rotor_over_period(speeds[0], target[0], lag, kf)
    m1, e1 = rotor_over_period(speeds[1], target[1], lag, kf)
    m2, e2 = rotor_over_period(speeds[2], target[2], lag, kf)
    m3, e3 = rotor_over_period(speeds[3], target[3], lag, kf)
    m4, e4 = rotor_over_period(speeds[4], target[4], lag, kf)
    m5, e5 = rotor_over_period(speeds[5], target[5], lag, kf)
    return (m0, m1, m2, m3, m4, m5), (e0, e1, e2, e3, e4, e5)
