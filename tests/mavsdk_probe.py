"""One row of the MAVSDK plugin-call catalogue (tests/mavsdk_plugins.py): a MAVSDK call a
multicopter script makes, run against a connected session, and what it must answer.

A probe is an async function of the session that makes the call, checks what the call is
for (the vehicle climbs, the value arrives, the file downloads: each a condition with a
deadline) and returns the call's answer as a short string, usually the MAVSDK result
(``SUCCESS``, ``COMMAND_DENIED``, ...). The test asserts that string equals ``answer``.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["DIFFERS", "REFUSED", "STATUSES", "SUPPORTED", "Probe", "registrar"]

SUPPORTED = "supported"
"""The pair answers as PX4 SITL does, and does what PX4 does."""
REFUSED = "refused as PX4 does"
"""The call fails on the pair and on PX4 SITL alike (a multicopter cannot transition, ...)."""
DIFFERS = "unsupported"
"""The pair answers otherwise than PX4 SITL (unsupported, or served differently)."""
STATUSES = (SUPPORTED, REFUSED, DIFFERS)

ProbeFn = Callable[[Any], Awaitable[str]]


@dataclass(frozen=True)
class Probe:
    """A MAVSDK call and the answer the pair must give (module docstring).

    Parameters
    ----------
    plugin, call
        MAVSDK's plugin (``Action``) and the call as a script writes it.
    answer
        What ``run`` must return: the call's answer on the pair.
    does
        What else the probe checks (what the vehicle did, what arrived), for the table.
    px4
        PX4 SITL's answer where it differs from the pair's; empty when the same.
    refused
        The answer is a refusal that PX4 SITL gives too (``px4`` then stays empty).
    pending
        The helper building the feature (``manual``): the probe is skipped until it lands.
    case
        A suffix telling two probes of one call apart in the test id.
    timeout_s
        Wall-time budget of the whole probe.
    """

    plugin: str
    call: str
    answer: str
    run: ProbeFn
    does: str = ""
    px4: str = ""
    refused: bool = False
    pending: str = ""
    case: str = ""
    timeout_s: float = 20.0

    def __post_init__(self) -> None:
        if self.refused and self.px4:
            raise ValueError(f"{self.id}: a refusal as PX4's has no PX4 answer of its own")

    @property
    def id(self) -> str:
        """The pytest id: ``Plugin.method`` (``-case`` when one call has several probes)."""
        name = f"{self.plugin}.{self.call.split('(')[0]}"
        return f"{name}-{self.case}" if self.case else name

    @property
    def status(self) -> str:
        if self.px4:
            return DIFFERS
        return REFUSED if self.refused else SUPPORTED


def registrar(into: list[Probe]) -> Callable[..., Callable[[ProbeFn], ProbeFn]]:
    """A decorator that appends a :class:`Probe` of the decorated function to ``into``,
    in the order the functions are written (the order the session runs them in)."""

    def probe(plugin: str, call: str, answer: str = "SUCCESS", **fields: Any) -> Callable[[ProbeFn], ProbeFn]:
        def register(fn: ProbeFn) -> ProbeFn:
            into.append(Probe(plugin, call, answer, fn, **fields))
            return fn

        return register

    return probe
