"""Wind: the air's velocity over the ground, NED m/s, as a function of time.

The planar plant's aerodynamic terms (seed 000, eq. 1) act on airspeed, so wind enters
only through ``velocity - wind``. A steady wind plus an optional sinusoidal gust is enough
to study disturbance rejection without a random process in the loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hexlink.pickling import reduce_by_init

__all__ = ["CALM", "Wind"]


@dataclass(frozen=True)
class Wind:
    """Steady wind ``mean_ned_mps`` plus a gust of amplitude ``gust_ned_mps`` and period ``gust_period_s``."""

    mean_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_period_s: float = 10.0

    def at(self, t_s: float) -> tuple[float, float, float]:
        """Wind velocity at plant time ``t_s``."""
        if self.gust_ned_mps == (0.0, 0.0, 0.0):
            return self.mean_ned_mps
        s = math.sin(2.0 * math.pi * t_s / self.gust_period_s)
        m, g = self.mean_ned_mps, self.gust_ned_mps
        return (m[0] + s * g[0], m[1] + s * g[1], m[2] + s * g[2])

    def __reduce__(self) -> tuple[type, tuple]:
        return reduce_by_init(self)  # picklable when compiled (hexlink.pickling)


CALM = Wind()
