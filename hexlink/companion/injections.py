"""Failure injections on their way from the vehicle to the plant (docs/plant-link.md#rotor-failures).

:class:`InjectionRelay` is the companion core's bookkeeping of MAV_CMD_INJECT_FAILURE: the
vehicle's :class:`~hexlink.vehicle.failure_injection.FailureInjected` events become one
pending injection per rotor (a newer one for a rotor wins), each reported to the controller
once (:meth:`InjectionRelay.due_reports`), packed into the next answers to the plant until
the plant acknowledges it (re-sent after ``resend_us`` of plant time, given up after
``max_sends``, :meth:`InjectionRelay.packets`), and forgotten on the plant's COMMAND_ACK
(:meth:`InjectionRelay.on_ack`). Sans-IO: the core sends and says what this returns.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import NamedTuple

from pymavlink.dialects.v20 import common as mavlink

from hexlink.plant_link import (
    MotorInjection,
    injection_text,
    pack_motor_injection,
    read_injection_ack,
)
from hexlink.vehicle.failure_injection import FailureInjected

__all__ = ["FailureReport", "InjectionRelay"]

_ACCEPTED = mavlink.MAV_RESULT_ACCEPTED


class FailureReport(NamedTuple):
    """A rotor failure the companion knows of: rotor ``rotor`` (1..6) keeps
    ``effectiveness`` (0..1) of its thrust from ``time_s`` (s, the companion's clock: the
    plant time of the control step that first knew it; 1 is a restored rotor)."""

    rotor: int
    effectiveness: float
    time_s: float


class _Injection:
    """A failure on its way to the plant: sent ``sends`` times, last at ``sent_us``."""

    __slots__ = ("injection", "reported", "sends", "sent_us")

    def __init__(self, injection: MotorInjection) -> None:
        self.injection = injection
        self.reported = False
        self.sends = 0
        self.sent_us = 0


class InjectionRelay:
    """Pending injections by rotor, what was learnt and sent (module docstring).

    ``say(text, severity)`` is how a given-up or refused injection is told (the core's
    ground-station report)."""

    def __init__(self, say: Callable[[str, int], None], resend_us: int = 100_000, max_sends: int = 5) -> None:
        self._say = say
        self._resend_us = resend_us
        self._max_sends = max_sends
        self._pending: dict[int, _Injection] = {}  # by rotor: not yet acknowledged
        self.reported: list[FailureReport] = []  # every failure learnt, oldest first
        self.sent = 0  # injections sent to the plant (re-sends counted)
        self.acknowledged = 0  # ... and accepted by it

    def __bool__(self) -> bool:
        """True while an injection waits to be reported or acknowledged."""
        return bool(self._pending)

    def take(self, events: Iterable) -> None:
        """The vehicle's events; the failure injections among them are queued."""
        for event in events:
            if isinstance(event, FailureInjected):
                injection = MotorInjection(event.rotor, event.effectiveness, event.failure_type)
                self._pending[event.rotor] = _Injection(injection)  # a newer one for a rotor wins

    def due_reports(self, now_s: float) -> list[FailureReport]:
        """The injections not yet reported to the controller, as reports at ``now_s``."""
        out = []
        for rotor, pending in self._pending.items():
            if not pending.reported:
                pending.reported = True
                report = FailureReport(rotor, pending.injection.effectiveness, now_s)
                self.reported.append(report)
                out.append(report)
        return out

    def packets(self, mav, target_system: int, now_us: int) -> list[bytes]:
        """The injections due in this answer: those never sent, and those unacknowledged
        for ``resend_us``; one given up after ``max_sends`` is said."""
        out = []
        for rotor, pending in list(self._pending.items()):
            if pending.sends and now_us - pending.sent_us < self._resend_us:
                continue
            if pending.sends >= self._max_sends:
                del self._pending[rotor]
                self._say(f"the plant did not acknowledge the failure injection "
                          f"({injection_text(pending.injection)}) sent {pending.sends} times",
                          mavlink.MAV_SEVERITY_WARNING)
                continue
            out.append(pack_motor_injection(mav, pending.injection, target_system, pending.sends))
            pending.sends += 1
            pending.sent_us = now_us
            self.sent += 1
        return out

    def on_ack(self, fields: tuple) -> None:
        """The plant's COMMAND_ACK: an injection it took (done with it) or refused (said)."""
        got = read_injection_ack(fields)
        if got is None:
            return
        result, rotor = got
        pending = self._pending.get(rotor)
        if pending is not None and pending.sends:
            del self._pending[rotor]  # an injection queued since is not sent yet: it stays
        if result == _ACCEPTED:
            self.acknowledged += 1
        else:
            self._say(f"the plant refused the failure injection for rotor {rotor} "
                      f"(MAV_RESULT {result})", mavlink.MAV_SEVERITY_WARNING)
