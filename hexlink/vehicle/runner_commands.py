"""The runner's own commands to the vehicle (arm, modes, take-off) and its rotor-failure
report: what a companion process or a test asks of :class:`hexlink.vehicle.facade.Vehicle`
directly, without a ground station. Each returns None or the refusal (one sentence); the
messages they cause go out with the vehicle's next ``handle`` / ``tick`` / ``observe``.

A mixin of :class:`~hexlink.vehicle.facade.Vehicle` (the facade wires the parts these use):
split from it by job, so the facade keeps to wiring and the MAVLink entry points.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import common as mavlink2

from hexlink.vehicle.modes import Mode

if TYPE_CHECKING:
    from hexlink.params import Params
    from hexlink.vehicle.commander import Commander
    from hexlink.vehicle.outbox import Outbox
    from hexlink.vehicle.reporter import Reporter

__all__ = ["RunnerCommands"]


class RunnerCommands:
    """The runner's direct commands (module docstring)."""

    params: Params
    _reporter: Reporter
    _commander: Commander
    _outbox: Outbox
    _rotor_failure_mode: str

    # The facade's own (defined here too, so that the compiled build's classes know them).
    @property
    def mode(self) -> str:
        raise NotImplementedError

    def _drain(self) -> list:
        raise NotImplementedError

    def arm(self, now_s: float) -> str | None:
        """Arm; None on success, else the reason it was refused (one sentence)."""
        self._reporter.clock(now_s)
        return self._commander.arm(force=False).reason

    def disarm(self, now_s: float, force: bool = False) -> str | None:
        """Disarm; refused in the air unless ``force``."""
        self._reporter.clock(now_s)
        return self._commander.disarm(force=force).reason

    def start_mission(self, now_s: float) -> str | None:
        """Switch to AUTO.MISSION from the first item; None or the refusal reason."""
        self._reporter.clock(now_s)
        return self._commander.start_mission_from(0).reason

    def hold(self, now_s: float) -> str | None:
        """AUTO.LOITER (pause)."""
        self._reporter.clock(now_s)
        return self._commander.set_mode(Mode.LOITER).reason

    def on_rotor_failure(self, response: Any, now_s: float) -> list:
        """The controller knows of a rotor failure and has chosen its response
        (:class:`hexlink.control.fault_tolerance.FaultResponse`: ``fault`` with rotor,
        effectiveness and source, ``mode``, ``action``). Says so as PX4 does (a CRITICAL
        STATUSTEXT), reports CRITICAL (EMERGENCY if uncontrollable) in HEARTBEAT while armed,
        and, where the response lands, switches to AUTO.LAND. Returns what to send."""
        self._reporter.clock(now_s)
        fault = response.fault
        self._rotor_failure_mode = response.mode
        found = "detected" if fault.source == "detected" else "reported"
        # One STATUSTEXT (50 characters at most): "Motor 6 failure detected: attitude freed, landing".
        if response.action == "land":
            what = {"yaw_free": "yaw given up, landing", "spinning": "heading spins, landing",
                    "five_rotors": "attitude freed, landing"}.get(
                response.mode, "landing")
        else:
            what = "full control, flying on"
        self._outbox.say(f"Motor {fault.rotor} failure {found}: {what}", mavlink2.MAV_SEVERITY_CRITICAL)
        if response.action == "land" and self._commander.armed and self.mode != Mode.LAND:
            refused = self._commander.set_mode(Mode.LAND).reason
            if refused:
                self._outbox.say(f"Failsafe land refused: {refused}", mavlink2.MAV_SEVERITY_CRITICAL)
        return self._drain()

    def land(self, now_s: float) -> str | None:
        """AUTO.LAND, straight down where the vehicle is."""
        self._reporter.clock(now_s)
        return self._commander.set_mode(Mode.LAND).reason

    def return_to_launch(self, now_s: float) -> str | None:
        """AUTO.RTL."""
        self._reporter.clock(now_s)
        return self._commander.set_mode(Mode.RTL).reason

    def takeoff(self, now_s: float, altitude_m: float | None = None) -> str | None:
        """AUTO.TAKEOFF to ``altitude_m`` above home (``MIS_TAKEOFF_ALT`` if None)."""
        self._reporter.clock(now_s)
        altitude = self.params.takeoff_altitude_m if altitude_m is None else altitude_m
        return self._commander.takeoff(altitude).reason
