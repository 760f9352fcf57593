"""The vehicle's outbox: messages queued in one call of ``handle``/``tick``/``observe``.

Every part of the vehicle that talks appends here, in the order things happen; the facade
drains it at the end of the call. STATUSTEXTs longer than one message go out in chunks
that share an id (MAVLink 2's STATUSTEXT ``id``/``chunk_seq``), a new id per long text.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import common as mavlink2

from hexlink import telemetry

__all__ = ["Note", "Outbox"]


class Note(NamedTuple):
    """A STATUSTEXT to say: one sentence and its MAV_SEVERITY."""

    text: str
    severity: int


class Outbox:
    """Messages to send, oldest first."""

    def __init__(self) -> None:
        self._messages: list[Any] = []
        self._chunk_id = 0

    def append(self, msg: Any) -> None:
        self._messages.append(msg)

    def extend(self, msgs: Iterable[Any]) -> None:
        self._messages.extend(msgs)

    def say(self, text: str, severity: int = mavlink2.MAV_SEVERITY_INFO) -> None:
        """Queue ``text`` as STATUSTEXT, in chunks if it is long."""
        if len(text) > telemetry.STATUSTEXT_CHUNK:
            self._chunk_id = self._chunk_id % 0xFFFF + 1
        self._messages += telemetry.statustext(text, severity, self._chunk_id)

    def note(self, note: Note | None) -> None:
        """Say ``note``, if there is one."""
        if note is not None:
            self.say(note.text, note.severity)

    def drain(self) -> list[Any]:
        """The messages queued so far, oldest first; the outbox is empty afterwards."""
        out, self._messages = self._messages, []
        return out
