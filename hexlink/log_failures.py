"""Rotor failures a log records: a ground station's accepted MAV_CMD_INJECT_FAILURE (at its
COMMAND_ACK) and the plant's sentence that a failure took effect
(``rotor 3 at 0 % from t = 12.000 s``, :mod:`hexlink.failures`). ``hexlink report`` lists
them and marks them on its time plots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from hexlink.failures import MOTOR_FAILURE_TYPES, MOTOR_UNIT, ROTORS, parse_rotor_announcement
from hexlink.plant_link import INJECT_FAILURE, PLANT_COMPONENT_ID
from hexlink.tlog import read_tlog

__all__ = ["LoggedFailure", "logged_failures"]

_MAV_RESULT_ACCEPTED = 0
_FAILURE_TYPES = ("COMMAND_LONG", "COMMAND_ACK", "STATUSTEXT")
_TYPE_WORDS = {0: "restored", 1: "off"}


@dataclass(frozen=True)
class LoggedFailure:
    """A rotor failure the log records.

    Attributes
    ----------
    time_s : float, s since the log's first record (the plots' clock, as ``Flight.time_s``).
    rotors : tuple of int, 1..6 (all six for a command's instance 0).
    effectiveness : float, the fraction of its thrust each keeps (0 stopped, 1 restored).
    kind : ``"command"`` (a ground station's MAV_CMD_INJECT_FAILURE, accepted: at its
        COMMAND_ACK) or ``"plant"`` (the plant's sentence that the failure took effect).
    text : str, one line saying it.
    """

    time_s: float
    rotors: tuple[int, ...]
    effectiveness: float
    kind: str
    text: str

    def as_dict(self) -> dict:
        return {"time_s": round(self.time_s, 6), "rotors": list(self.rotors),
                "effectiveness": round(self.effectiveness, 6), "kind": self.kind, "text": self.text}


def _command_failure(msg) -> tuple[tuple[int, ...], float, str] | None:
    """(rotors, effectiveness, words) of a COMMAND_LONG injecting a rotor failure that the
    vehicle can accept; None for any other command."""
    unit, failure_type, instance = msg.param1, msg.param2, msg.param3
    if msg.command != INJECT_FAILURE or not all(map(math.isfinite, (unit, failure_type, instance))):
        return None
    if round(unit) != MOTOR_UNIT:
        return None
    effectiveness = MOTOR_FAILURE_TYPES.get(round(failure_type))
    if effectiveness is None or not 0 <= round(instance) <= ROTORS:
        return None
    rotors = tuple(range(1, ROTORS + 1)) if round(instance) == 0 else (round(instance),)
    which = "all rotors" if len(rotors) > 1 else f"rotor {rotors[0]}"
    word = _TYPE_WORDS.get(round(failure_type), f"slow ({effectiveness * 100.0:.0f} %)")
    return rotors, effectiveness, f"{which} {word}"


def logged_failures(log_path: str | Path, start_time_us: int) -> list[LoggedFailure]:
    """The rotor failures in a log, in file order (module docstring).

    A command counts when a COMMAND_ACK MAV_CMD_INJECT_FAILURE ACCEPTED addressed to its
    sender follows it; the companion's own injections to the plant (addressed to the
    plant's component) and a ground station's retries of an accepted command (``confirmation``
    > 0, the same parameters) do not: the plant's sentence says when those took effect.

    Parameters
    ----------
    log_path : the ``.tlog``.
    start_time_us : the log's first record time (``Flight.start_time_us``), us.
    """
    found: list[LoggedFailure] = []
    waiting: dict[tuple[int, int], tuple] = {}  # sender -> (rotors, effectiveness, words, params)
    last_accepted: dict[tuple[int, int], tuple] = {}
    for time_us, msg in read_tlog(log_path, types=_FAILURE_TYPES):
        kind = msg.get_type()
        time_s = (time_us - start_time_us) / 1e6
        if kind == "STATUSTEXT":
            said = parse_rotor_announcement(msg.text)
            # A lockstep plant re-sends a state datagram the companion did not answer, its
            # announcement with it: the same sentence (the same "from t") is one failure.
            if said is not None and not any(f.kind == "plant" and f.text == msg.text for f in found):
                found.append(LoggedFailure(time_s, (said.rotor,), said.effectiveness, "plant", msg.text))
        elif kind == "COMMAND_LONG":
            failure = _command_failure(msg)
            sender = (msg.get_srcSystem(), msg.get_srcComponent())
            if failure is None or msg.target_component == PLANT_COMPONENT_ID:
                continue
            params = (msg.param1, msg.param2, msg.param3)
            if msg.confirmation > 0 and last_accepted.get(sender) == params:
                continue  # a retry: accepted again, executed once
            waiting[sender] = (*failure, params)
        elif kind == "COMMAND_ACK" and msg.command == INJECT_FAILURE:
            target = (msg.target_system, msg.target_component)
            sender = target if target in waiting else next(iter(waiting), None) if target == (0, 0) else None
            if sender is None:
                continue
            rotors, effectiveness, words, params = waiting.pop(sender)
            if msg.result == _MAV_RESULT_ACCEPTED:
                last_accepted[sender] = params
                found.append(LoggedFailure(time_s, rotors, effectiveness, "command",
                                           f"{words}: MAV_CMD_INJECT_FAILURE from {sender[0]}/{sender[1]} accepted"))
    return found
