"""Fly a mission without a ground station: load it, arm and start it at the first valid state.

One starter for everything that flies a mission file on its own: ``hexlink companion
--mission``, the SITL launcher (``hexlink sitl MISSION``, :mod:`sim.sitl`) and the
golden-log recorder (``tests/make_golden_logs.py``). It is the core's ``on_state`` hook
(:class:`hexlink.companion.core.CompanionCore`): called with each state before its control
step, so the mission starts at the very state the vehicle first accepts it (t = 0 when the
plant starts, as the in-process runner starts), not a period later.
"""

from __future__ import annotations

from collections.abc import Callable

from hexlink.flight_plan import VehicleProtocol
from hexlink.mission.items import Mission
from hexlink.state import VehicleState

__all__ = ["MissionStarter"]


class MissionStarter:
    """``on_state`` hook: load ``mission`` now, arm and start it at the first state it can.

    Parameters
    ----------
    vehicle : the vehicle state machine (its ``load_mission`` may raise ``MissionError``).
    mission : the mission to fly.
    on_refusal : ``on_refusal(reason)`` each time the vehicle refuses for a new reason (one
        sentence); the starter tries again at the next state.

    Attributes
    ----------
    started : True once the vehicle armed and started the mission.
    refusal : the last refusal (None: none yet, or started).
    """

    def __init__(self, vehicle: VehicleProtocol, mission: Mission,
                 on_refusal: Callable[[str], None] | None = None):
        self.vehicle = vehicle
        self.on_refusal = on_refusal
        self.started = False
        self.refusal: str | None = None
        vehicle.load_mission(mission)

    def __call__(self, state: VehicleState, now_s: float) -> None:
        if self.started:
            return
        # The vehicle arms only with a valid state: let it see this one first.
        self.vehicle.observe(state, [0.0] * 6, None, now_s)
        refusal = self.vehicle.arm(now_s) or self.vehicle.start_mission(now_s)
        if refusal is not None and refusal != self.refusal and self.on_refusal is not None:
            self.on_refusal(refusal)
        self.refusal = refusal
        self.started = refusal is None
