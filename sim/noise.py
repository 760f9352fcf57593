"""Seed 000 test 5's noise model: Gaussian noise on the trajectory loop's outputs.

The paper (Section 4, test 5) adds noise whose mean ranges over 1-8 % of the command and
whose standard deviation ranges over 0.01-0.05 m/s on the velocities and 0.03-0.05 rad/s
on the heading rate (printed "0.05 to 0.03"). Each run draws its own bias and deviations
from those ranges; every draw goes through one seeded generator, so a run is reproducible
from its seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hexlink.errors import HexlinkError

__all__ = ["CommandDisturbance", "CommandNoise", "NoiseSeedError"]


class NoiseSeedError(HexlinkError, ValueError):
    """A noise seed numpy cannot take (negative, or not an integer); one sentence."""


@dataclass(frozen=True)
class CommandDisturbance:
    """One sample: relative bias and additive noise per channel (n, e, d, heading rate)."""

    bias: tuple[float, float, float, float]
    noise: tuple[float, float, float, float]


class CommandNoise:
    """Draws the per-run bias/std once, then a noise sample per control step."""

    def __init__(self, rng: np.random.Generator, bias, std):
        self._rng = rng
        self.bias = tuple(float(b) for b in bias)
        self.std = tuple(float(s) for s in std)
        self._block: np.ndarray | None = None
        self._next = 0

    @classmethod
    def from_seed(cls, seed: int) -> CommandNoise:
        """The paper's per-run draw from ``seed`` (an integer >= 0, as numpy requires)."""
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise NoiseSeedError(f"a noise seed is an integer of 0 or more, not {seed!r}")
        rng = np.random.default_rng(seed)
        # The paper gives the noise's mean as 1 to 8 percent: positive, drawn per channel.
        bias = rng.uniform(0.01, 0.08, size=4)
        std = (*rng.uniform(0.01, 0.05, size=3), rng.uniform(0.03, 0.05))
        return cls(rng, bias, std)

    def sample(self) -> CommandDisturbance:
        # Draw in blocks: one numpy call per step would cost more than the controller.
        if self._block is None or self._next >= len(self._block):
            self._block = self._rng.standard_normal((4096, 4)) * np.asarray(self.std)
            self._next = 0
        row = self._block[self._next]
        self._next += 1
        return CommandDisturbance(self.bias, (float(row[0]), float(row[1]), float(row[2]), float(row[3])))
