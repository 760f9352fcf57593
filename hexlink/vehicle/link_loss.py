"""GCS link loss: heartbeat tracking and the failsafe decision (PX4's COM_DL_LOSS_T and
NAV_DLL_ACT).

A ground station is any peer whose HEARTBEAT has a system id other than the vehicle's (the
facade filters, and counts only signed HEARTBEATs when signing is required). The link is
lost after ``COM_DL_LOSS_T`` seconds without one, once one was seen; it is regained by the
next. :meth:`LinkLossMonitor.check` says what to do when it is lost; the facade does it.

The decision (:func:`link_loss_response`): on the ground, or with NAV_DLL_ACT "continue",
carry on; otherwise hold, return or land, never overriding a landing already under way
(AUTO.LAND, or AUTO.RTL unless the action is "land"). The mode is not restored when the
link comes back (PX4 neither).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from pymavlink.dialects.v20 import common as mavlink2

from hexlink.vehicle.modes import Mode

__all__ = ["LinkLossMonitor", "LinkLossResponse", "link_loss_response"]

_ACTION_MODES = {"hold": Mode.LOITER, "return": Mode.RTL, "land": Mode.LAND}


class LinkLossResponse(NamedTuple):
    """What to do about a lost link: say ``text`` at ``severity`` (MAV_SEVERITY), then
    switch to ``mode`` unless it is None."""

    text: str
    severity: int
    mode: str | None


def link_loss_response(silence_s: float, action: str, in_flight: bool,
                       mode: str) -> LinkLossResponse:
    """The failsafe for a link silent for ``silence_s`` seconds, with NAV_DLL_ACT
    ``action`` ("continue", "hold", "return" or "land"), in flight (armed and off the
    ground) or not, in ``mode``."""
    lost = f"GCS link lost for {silence_s:.0f} s"
    if not in_flight or action == "continue":
        return LinkLossResponse(f"{lost}: continuing", mavlink2.MAV_SEVERITY_WARNING, None)
    target = _ACTION_MODES[action]
    if mode == Mode.LAND or (mode == Mode.RTL and target != Mode.LAND):
        return LinkLossResponse(f"{lost}: already {mode}", mavlink2.MAV_SEVERITY_WARNING, None)
    return LinkLossResponse(f"{lost}: {target} (NAV_DLL_ACT {action})",
                            mavlink2.MAV_SEVERITY_CRITICAL, target)


class LinkLossMonitor:
    """When the last GCS heartbeat came, and whether the link counts as lost."""

    def __init__(self) -> None:
        self._seen = False
        self._last_heartbeat_s = -math.inf
        self._lost = False

    @property
    def lost(self) -> bool:
        return self._lost

    def heartbeat(self, now_s: float) -> bool:
        """A ground station's HEARTBEAT at ``now_s``; True if it regains a lost link."""
        self._seen = True
        self._last_heartbeat_s = now_s
        regained, self._lost = self._lost, False
        return regained

    def check(self, now_s: float, *, timeout_s: float, action: str, in_flight: bool,
              mode: str) -> LinkLossResponse | None:
        """The response if the link is lost at ``now_s`` (more than ``timeout_s`` seconds
        since the last heartbeat), once per loss; None otherwise."""
        if not self._seen or self._lost:
            return None
        silence_s = now_s - self._last_heartbeat_s
        if silence_s <= timeout_s:
            return None
        self._lost = True
        return link_loss_response(silence_s, action, in_flight, mode)
