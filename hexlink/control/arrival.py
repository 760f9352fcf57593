"""Arrival and hold at a waypoint: the rule the three guidance loops share.

``lelkov`` (:mod:`hexlink.control.trajectory`), ``path`` (:mod:`hexlink.control.path`) and
the omni controller (:mod:`hexlink.control.omni`) each decide for themselves whether the
vehicle has *arrived* at its current waypoint:

* ``lelkov``: inside the acceptance radius or past the plane through the vertex normal to
  the leg (seed 000, erratum 14, docs/errata.md: :func:`reached`);
* ``path``: its reference point has passed the vertex (a zero-length leg: the vehicle is
  inside the radius), and the vehicle is within ``max_lag_m`` of the reference, holding or
  not; its last waypoint without a hold counts as for ``lelkov``;
* omni: inside the radius (:func:`inside_radius`) AND the attitude error below
  ``attitude_tolerance_rad``.

What happens next is this module's one rule, :func:`hold_step`:

1. Not holding: arrival starts the hold, which ends at ``now + hold_s``; a waypoint
   without a hold is passed at once.
2. Holding: the hold is waited out whatever the vehicle does meanwhile (a gust that carries
   it out of the radius neither restarts nor stops the hold) and is over at exactly
   ``hold_until_s``.
3. Over: the loop moves on to the next waypoint. The last waypoint makes the route done
   only while the vehicle is there (the loop's own test of the vehicle); until then the
   hold stays over, so it is never started afresh.

A gust can therefore delay the end of a route but never hold a vehicle at a waypoint for
ever. This is the meaning ``path`` had; ``lelkov`` and omni used to require the arrival
again when a hold at an intermediate waypoint ended (a vehicle that drifted out waited
until it came back). Unifying them changed no flight of the tests, the golden logs or the
paper table (``python -m sim.paper_table``), where a holding vehicle stays arrived; it
does change flights made for it: ``lelkov`` holding 3 s inside a 5 cm radius in gusts now
moves on at the end of the hold instead of 0.1 s later, when the gust brings it back.

``hold_until_s`` is the loops' memory of the hold: :data:`NOT_HOLDING` (any negative value)
when no hold has started, else the hold's end, s (plant time, which starts at 0, so a
started hold's end is never negative). Plain floats and booleans, compiled with mypyc: the
loops call this at 250 Hz, and (bool, float) returns as a C struct, allocating nothing.
"""

from __future__ import annotations

from typing import Final

from hexlink.control.route import Route

__all__ = ["NOT_HOLDING", "hold_step", "inside_radius", "past_plane", "reached"]

NOT_HOLDING: Final = -1.0  # hold_until_s when no hold has started (any negative value)


def inside_radius(route: Route, index: int, pn: float, pe: float, pd: float) -> bool:
    """Whether NED position (pn, pe, pd), m, is inside vertex ``index``'s acceptance radius
    (on the sphere counts as inside); always at the take-off point (``Route.take_off``:
    where the vehicle stands, whatever its estimate says)."""
    if index == 1 and route.take_off:
        return True
    b = route.vertices[index]
    dn, de, dd = pn - b[0], pe - b[1], pd - b[2]
    radius = route.radius_m[index]
    return dn * dn + de * de + dd * dd <= radius * radius


def past_plane(route: Route, index: int, pn: float, pe: float, pd: float) -> bool:
    """Whether (pn, pe, pd) is on or past the plane through vertex ``index`` normal to the
    leg that ends there (erratum 14); never for a zero-length leg, which has no plane."""
    b = route.vertices[index]
    _, t, length = route.legs[index]
    return length > 0.0 and (pn - b[0]) * t[0] + (pe - b[1]) * t[1] + (pd - b[2]) * t[2] >= 0.0


def reached(route: Route, index: int, pn: float, pe: float, pd: float) -> bool:
    """Erratum 14's arrival: inside the acceptance radius or past the plane through the vertex."""
    return inside_radius(route, index, pn, pe, pd) or past_plane(route, index, pn, pe, pd)


def hold_step(hold_s: float, hold_until_s: float, now_s: float, arrived: bool, may_leave: bool) -> tuple[bool, float]:
    """One control step of the hold at the current waypoint (the module's rule).

    Parameters
    ----------
    hold_s : the waypoint's hold time, s (<= 0: none)
    hold_until_s : the loop's memory: :data:`NOT_HOLDING` (negative) or the hold's end, s
    now_s : the step's time, s
    arrived : the loop's own arrival test this step; it starts the hold and is not looked
        at once the hold has started
    may_leave : False holds the vehicle at the waypoint after its hold: the last waypoint
        passes the vehicle's test of being there (ends the route only while it is there);
        True everywhere else

    Returns
    -------
    (leave, hold_until_s) : leave True: move on to the next waypoint (the last one: the
        route is done), and hold_until_s is :data:`NOT_HOLDING`; else stay, with the hold's
        memory for the next step (a hold over but not left keeps its end: it stays over).
    """
    if hold_until_s < 0.0:
        if not arrived:
            return False, NOT_HOLDING
        if not hold_s > 0.0:
            return may_leave, NOT_HOLDING  # no hold (NaN neither): passed at once
        hold_until_s = now_s + hold_s  # the hold starts
    if now_s < hold_until_s or not may_leave:
        return False, hold_until_s
    return True, NOT_HOLDING
