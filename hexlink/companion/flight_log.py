"""The companion's flight log: every packet of both links at the companion's clock, plus the
preamble and markers that make the log stand alone (:mod:`hexlink.log_preamble`,
docs/plant-link.md#logs).

:class:`FlightLog` is the core's writer: it stamps what it is given with the core's clock
(plant time in microseconds) and writes the preamble again whenever what it says (the
parameters, the mission, home) changed since the last one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any, NamedTuple, Protocol, cast

from hexlink.log_preamble import preamble_messages
from hexlink.params import Params

__all__ = ["FlightLog", "LogSink", "PreambleFacts"]


class LogSink(Protocol):
    """What the core writes its log to (a :class:`hexlink.tlog.TlogWriter` is one):
    ``write(data, time_us)`` with raw bytes or a pymavlink message, time in microseconds."""

    def write(self, data, time_us: int) -> None: ...


class PreambleFacts(NamedTuple):
    """What a preamble says: the airframe and controller flown, the parameters in force, the
    mission and home, the control period (s), the model's rotor time constant (s)."""

    airframe_name: str
    controller_name: str
    params: Params | None
    mission: Any
    home: tuple[float, ...]
    control_period_s: float
    motor_tau_s: float = 0.0
    navigation: tuple[tuple[str, str], ...] = ()  # the filter flown on (preamble tokens)


class FlightLog:
    """Writes to ``sink`` (nothing at all when it is None) at ``clock()`` microseconds."""

    def __init__(self, sink: LogSink | None, clock: Callable[[], int]):
        self.sink = sink
        self._clock = clock
        self._preamble_key: tuple | None = None

    def write(self, data) -> None:
        """One packet (bytes) or message."""
        if self.sink is not None:
            self.sink.write(data, self._clock())

    def write_all(self, raws: Iterable[bytes]) -> None:
        if self.sink is not None:
            now = self._clock()
            for raw in raws:
                self.sink.write(raw, now)

    def write_messages(self, messages: Iterable) -> None:
        if self.sink is not None:
            now = self._clock()
            for msg in messages:
                self.sink.write(msg, now)

    def write_preamble(self, facts: PreambleFacts, force: bool = False) -> None:
        """The preamble, when the log opens (``force``) and whenever the parameters, the
        mission or home changed since the last one."""
        if self.sink is None:
            return
        params = facts.params
        # repr, not ==: NaN mission params never compare equal.
        key = (None if params is None else params.version, repr(facts.mission), facts.home)
        if force or key != self._preamble_key:
            self._preamble_key = key
            self.write_messages(preamble_messages(facts.airframe_name, facts.controller_name, params,
                                                  facts.mission, cast("tuple[float, float, float]", facts.home),
                                                  facts.control_period_s,
                                                  facts.motor_tau_s, dict(facts.navigation)))

    def forget_preamble(self) -> None:
        """A gains marker was written (it holds every parameter): the next rebuild writes
        the preamble again."""
        self._preamble_key = None
