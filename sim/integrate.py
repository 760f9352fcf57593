"""Fixed-step fourth-order Runge-Kutta on plain float lists.

The plants have the python-control shape ``f(t, x, u, params) -> dx``. A fixed step keeps
lockstep SITL and the in-process runner bit-for-bit identical; plain floats keep one step
in microseconds (see docs/architecture.md#style).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["rk4_step"]

# f(t, x, u, params) -> dx/dt; x and dx/dt are lists of floats (the compiled build checks).
Derivative = Callable[[float, list[float], Any, Any], list[float]]


def rk4_step(f: Derivative, t: float, x: list[float], u: Any, params: Any, dt: float) -> list[float]:
    """One RK4 step of ``dx/dt = f(t, x, u, params)`` with ``u`` held over the step."""
    h2 = 0.5 * dt
    k1 = f(t, x, u, params)
    x2 = [xi + h2 * ki for xi, ki in zip(x, k1)]
    k2 = f(t + h2, x2, u, params)
    x3 = [xi + h2 * ki for xi, ki in zip(x, k2)]
    k3 = f(t + h2, x3, u, params)
    x4 = [xi + dt * ki for xi, ki in zip(x, k3)]
    k4 = f(t + dt, x4, u, params)
    h6 = dt / 6.0
    return [
        xi + h6 * (a + 2.0 * b + 2.0 * c + d)
        for xi, a, b, c, d in zip(x, k1, k2, k3, k4)
    ]
