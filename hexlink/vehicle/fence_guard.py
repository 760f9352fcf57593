"""The vehicle's geofence and rally points: stored lists made shapes, and the breach watch.

:class:`FenceGuard` reads the committed fence and rally lists
(:class:`~hexlink.mission.transfer.MissionTransfer`'s ``fence`` and ``rally``) as shapes and
points about the local origin (again whenever the origin moves), gives the rally points to
the navigator (a return goes to the nearest of them and home), checks every accepted
state against the fence (:class:`~hexlink.vehicle.geofence.GeofenceMonitor`) and says what
SYS_STATUS reports: a geofence present only when there is one (a shape, or a
``GF_MAX_HOR_DIST``/``GF_MAX_VER_DIST`` limit), healthy unless breached.

The fence's return point (MAV_CMD_NAV_FENCE_RETURN_POINT, a .plan's ``breachReturn``) is
where a breach with ``GF_ACTION`` 3 (return) returns to, instead of home and the rally
points: the return climbs to ``RTL_RETURN_ALT`` if lower, flies there level and lands there,
as a return to a rally point does. Only that return: any other (a command, a failsafe)
goes home or to the nearest rally point. PX4 keeps the item in the fence it stores and
reads back, but its breach return is an ordinary RTL to home or a rally point (its
geofence loader skips the return point). MAVLink's common.xml defines the point as the
fence's return point and adds that rally points, where supported, "should be used
instead": hexlink takes the point a fence gives as the more specific instruction, and a
fence without one returns to the rally points as before.
"""

from __future__ import annotations

from collections.abc import Sequence

from pymavlink.dialects.v20 import common as mavlink2

from hexlink.mission.fence_items import Geofence, geofence_of, rally_of
from hexlink.mission.transfer import MissionTransfer
from hexlink.params import Params
from hexlink.vehicle.geofence import GeofenceMonitor
from hexlink.vehicle.modes import Mode
from hexlink.vehicle.navigator import Navigator
from hexlink.vehicle.outbox import Outbox

__all__ = ["FenceGuard"]

_MODES = {"hold": Mode.LOITER, "return": Mode.RTL, "land": Mode.LAND}


class FenceGuard:
    """Fence shapes, rally points and the breach watch (see the module docstring)."""

    def __init__(self, params: Params, transfer: MissionTransfer, navigator: Navigator,
                 outbox: Outbox) -> None:
        self._params = params
        self._transfer = transfer
        self._navigator = navigator
        self._outbox = outbox
        self._monitor = GeofenceMonitor()
        self._key: tuple = ()
        self.fence = Geofence()

    def _refresh(self) -> None:
        """Shapes and rally points again if the lists or the origin changed."""
        home = self._navigator.home
        key = (home, self._transfer.fence, self._transfer.rally)
        if key == self._key:
            return
        self._key = key
        self.fence = geofence_of(self._transfer.fence, home)
        self._navigator.rally_ned_m = rally_of(self._transfer.rally, home)
        self._monitor.reset()

    def on_committed(self, mission_type: int, count: int) -> None:
        self._refresh()
        what = "Geofence" if mission_type == 1 else "Rally points"
        self._outbox.say(f"{what}: {count} items" if count else f"{what} cleared")

    @property
    def present(self) -> bool:
        self._refresh()
        return (not self.fence.empty or self._params.get("GF_MAX_HOR_DIST") > 0.0
                or self._params.get("GF_MAX_VER_DIST") > 0.0)

    @property
    def healthy(self) -> bool:
        return not self._monitor.breached

    def check(self, position_ned_m: Sequence[float], *, in_flight: bool, mode: str) -> str | None:
        """One control period's check; the mode GF_ACTION asks for on a new breach, or None."""
        if not self.present:
            return None
        event = self._monitor.check(
            self.fence, position_ned_m, action=self._params.get("GF_ACTION"),
            max_horizontal_m=self._params.get("GF_MAX_HOR_DIST"),
            max_vertical_m=self._params.get("GF_MAX_VER_DIST"), in_flight=in_flight)
        if event is None:
            return None
        if event.action == "none":
            return None
        target = _MODES.get(event.action)
        text = event.text
        point = self.fence.return_point
        if target == Mode.RTL and target != mode and point is not None:
            self._navigator.breach_return_ned_m = point  # the return flies there (module docstring)
            text += " to the fence's return point"
        self._outbox.say(text, mavlink2.MAV_SEVERITY_CRITICAL)
        return None if target is None or target == mode else target
