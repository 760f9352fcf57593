"""The companion's answers to the plant: one answer per plant time (docs/plant-link.md).

In lockstep the plant waits for the answer to each state and sends the state again when
the answer is lost or late. A re-sent state (the same ``time_usec``) must get the very same
packets back, never a second controller step, so that packet loss cannot change a lockstep
flight: :class:`PlantAnswers` keeps the last answer and the plant time it answered, and sends
it again when asked. Every packet to the plant is logged as it goes out, one record per
packet (what replay reads back); an answer of several packets (failure injections before
the controls) goes out as one datagram.
"""

from __future__ import annotations

from hexlink.companion.flight_log import FlightLog
from hexlink.companion.ground_stations import Address, Link, Send

__all__ = ["PlantAnswers"]


class PlantAnswers:
    """The plant link's outgoing side of :class:`hexlink.companion.core.CompanionCore`.

    ``out`` is the core's list of :class:`Send` (shared with the ground-station side),
    ``address`` the plant's, ``log`` the core's flight log.
    """

    def __init__(self, out: list[Send], address: Address, log: FlightLog) -> None:
        self._out = out
        self.address: Address = address
        self._log = log
        self.answered_us = -1  # the plant time (us) of the state last answered (-1: none yet)
        self.resent = 0  # answers sent again for re-sent states
        self._packets: list[bytes] | None = None  # the last answer: the injections, then the controls

    def send(self, data: bytes) -> None:
        """One packet to the plant, logged (a heartbeat; an answer of one packet)."""
        self._out.append(Send(data, self.address, Link.PLANT))
        self._log.write(data)

    def answer(self, time_us: int, packets: list[bytes]) -> None:
        """Answer the state at plant time ``time_us`` with ``packets`` and keep them."""
        self.answered_us = time_us
        self._packets = packets
        self._send(packets)

    def resend(self) -> None:
        """The state answered last came again: the same answer again (if there was one)."""
        if self._packets is not None:
            self.resent += 1
            self._send(self._packets)

    def _send(self, packets: list[bytes]) -> None:
        if len(packets) == 1:
            self.send(packets[0])
            return
        self._out.append(Send(b"".join(packets), self.address, Link.PLANT))
        self._log.write_all(packets)
