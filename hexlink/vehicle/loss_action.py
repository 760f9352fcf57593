"""A lost input's failsafe: what the vehicle does when a stream it was flying on stops
(OFFBOARD's setpoints, COM_OBL_RC_ACT; the sticks of POSCTL and ALTCTL, NAV_RCL_ACT).

One rule for both: one CRITICAL STATUSTEXT saying what was lost and what the vehicle does;
then a hold, a return or a landing (a return or landing the commander refuses becomes a
hold, at least), or a disarm (PX4's terminate and disarm both cut the motors here, hexlink
having no flight termination). A disarmed vehicle only holds.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink2

from hexlink.vehicle.commander import Commander
from hexlink.vehicle.modes import Mode
from hexlink.vehicle.outbox import Outbox

__all__ = ["LOSS_ACTIONS", "take_loss_action"]

LOSS_ACTIONS = ("hold", "return", "land", "disarm")
"""The actions :func:`take_loss_action` takes."""

_DOING = {"return": "returning", "land": "landing", "hold": "holding", "disarm": "disarming"}
_MODES = {"return": Mode.RTL, "land": Mode.LAND, "hold": Mode.LOITER}


def take_loss_action(commander: Commander, outbox: Outbox, action: str, lost: str, disarmed: str) -> None:
    """Say ``"{lost}: {doing}"`` and take ``action`` (one of :data:`LOSS_ACTIONS`; a hold
    when disarmed); ``disarmed`` is the sentence of a disarm."""
    if not commander.armed:
        action = "hold"
    outbox.say(f"{lost}: {_DOING[action]}", mavlink2.MAV_SEVERITY_CRITICAL)
    if action == "disarm":
        commander.disarm(force=True, text=disarmed)
        commander.set_mode(Mode.LOITER)
        return
    mode = _MODES[action]
    refused = commander.set_mode(mode).reason
    if refused is not None and mode != Mode.LOITER:
        commander.set_mode(Mode.LOITER)  # a return or landing refused: hold, at least
