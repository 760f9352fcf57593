"""Motor models shared by the plants: thrust limits and the thrust-speed relation."""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["clamp_thrusts", "rotor_speed_radps"]


def clamp_thrusts(thrusts_n: Sequence[float], low_n: float, high_n: float) -> list[float]:
    """Clamp each commanded thrust to what the motor can give; NaN becomes ``low_n``.

    A NaN must never reach the integrator: one bad command would poison the state forever.
    """
    out: list[float] = []
    for t in thrusts_n:
        if not t >= low_n:  # also catches NaN
            t = low_n
        elif t > high_n:
            t = high_n
        out.append(t)
    return out


def rotor_speed_radps(thrust_n: float, thrust_coeff: float) -> float:
    """Signed rotor speed of a rotor giving ``thrust_n`` with ``f = k * w * |w|``."""
    w = math.sqrt(abs(thrust_n) / thrust_coeff)
    return w if thrust_n >= 0.0 else -w
