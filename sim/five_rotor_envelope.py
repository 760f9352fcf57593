"""What the omni-hex can still do on five rotors, from the rotors' limits alone:
``python -m sim.five_rotor_envelope`` (docs/airframes.md#omni-hex-with-five-rotors).

Physics first, control second: this says where a crash after a rotor loss is the airframe's
and where it would be the controller's. For each stopped rotor (E = 0) of seed 001's
airframe (+-6 N reversible rotors, 0.5 kg, the body drag of docs/airframes.md):

* which attitudes hold a hover (the broken pair's axis horizontal: the only force five rotors
  give along it is tied to the torque, :func:`hexlink.control.omni_fault.tied_force`, and a
  hover needs none), and the turn from level flight to the nearest of them;
* the most upward thrust at the best hover attitude (the weight on the diagonal of the two
  intact pairs) and with one pair lifting (the controller's landing attitude);
* the torque about each body axis at the landing attitude with the weight carried
  (:func:`torque_authority_nm`, by the five-rotor feasibility test
  :func:`hexlink.control.omni_fault.five_rotor_thrusts`), and the force along the broken
  axis that torque drags with it;
* the most horizontal deceleration at cruise (32 m/s, test 2's leg) with the weight held:
  the body drag plus the rotors' horizontal share, and the distance and time to stop.

Six rotors are given for comparison. Pure numbers, no flight: the matrix (``hexsim
failures``) is what the controller makes of them.
"""

from __future__ import annotations

import math

from hexlink.airframe import OmniHexParams, load_airframe
from hexlink.control.omni_fault import BROKEN_AXIS_FRD, five_rotor_thrusts, tied_force

__all__ = [
    "braking",
    "envelope",
    "hover_thrust_n",
    "main",
    "torque_authority_nm",
]

CRUISE_MPS = 32.0  # seed 000 test 2's leg, flown by the omni-hex (README)
_AXES = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def hover_thrust_n(params: OmniHexParams, pairs: int) -> float:
    """The most thrust (N) along one direction with zero torque, spread over ``pairs`` pairs
    of rotors whose axes are perpendicular: each pair's sum is within ``2 f_max``, so the
    best direction is their diagonal, ``2 f_max sqrt(pairs)`` (six rotors: 3 pairs; five:
    the 2 intact ones; one pair: 1)."""
    return 2.0 * min(params.thrust_max_n, -params.thrust_min_n) * math.sqrt(pairs)


def _landing_force(params: OmniHexParams, failed_rotor: int) -> tuple[float, float, float]:
    """The body force that carries the weight at the controller's landing attitude: along the
    next intact pair's axis (the x pair after a z loss, the z pair otherwise)."""
    weight = params.mass_kg * params.gravity_mps2
    if failed_rotor <= 2:
        return (weight, 0.0, 0.0)  # the x pair pushes along +x, which points up
    return (0.0, 0.0, -weight)  # level: the z pair lifts


def torque_authority_nm(params: OmniHexParams, failed_rotor: int, axis_frd: tuple[float, float, float],
                        force_frd: tuple[float, float, float] | None = None) -> float:
    """The largest torque (N m) about the body axis ``axis_frd`` (unit, either sense: the
    smaller of the two) that five rotors give while giving ``force_frd`` (N) in the intact
    plane (default: the weight at the landing attitude), with the force along the broken
    axis the torque ties to it; bisection on the feasibility test."""
    force = force_frd if force_frd is not None else _landing_force(params, failed_rotor)
    a = BROKEN_AXIS_FRD[failed_rotor - 1]
    best = math.inf
    for sense in (1.0, -1.0):
        lo, hi = 0.0, 10.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            torque = (sense * mid * axis_frd[0], sense * mid * axis_frd[1], sense * mid * axis_frd[2])
            tied = tied_force(torque, failed_rotor, params)
            along = force[0] * a[0] + force[1] * a[1] + force[2] * a[2]
            wrench = tuple(force[i] + (tied - along) * a[i] for i in range(3))
            if five_rotor_thrusts(wrench, torque, failed_rotor, params) is not None:
                lo = mid
            else:
                hi = mid
        best = min(best, lo)
    return best


def braking(params: OmniHexParams, rotor_force_n: float, speed_mps: float = CRUISE_MPS,
            step_s: float = 1e-4) -> tuple[float, float, float]:
    """(deceleration at ``speed_mps`` in m/s^2, distance in m and time in s to stop) with the
    rotors pushing back with ``rotor_force_n`` (N) and the body drag (the model's
    coefficient, still air) braking as well: ``m dv/dt = -(F + c v^2)``, integrated (no
    stop without the rotors: infinite distance and time)."""
    c = 0.5 * params.air_density_kgpm3 * abs(params.force_coeff_x * params.area_x_m2)
    m = params.mass_kg
    v, x, t = speed_mps, 0.0, 0.0
    first = (rotor_force_n + c * v * v) / m
    if rotor_force_n <= 0.0:
        return first, math.inf, math.inf  # drag alone only slows it as 1 / t: it never stops
    while v > 0.0:
        a = (rotor_force_n + c * v * v) / m
        x += v * step_s - 0.5 * a * step_s * step_s
        v -= a * step_s
        t += step_s
    return first, x, t


def envelope(params: OmniHexParams) -> list[dict]:
    """One row per stopped rotor (1..6) and one for six rotors (rotor 0): the figures of the
    module docstring."""
    weight = params.mass_kg * params.gravity_mps2
    rows = []
    for rotor in range(7):
        pairs = 3 if rotor == 0 else 2
        best = hover_thrust_n(params, pairs)
        one_pair = hover_thrust_n(params, 1)
        horizontal = math.sqrt(best * best - weight * weight)
        decel, distance, time_s = braking(params, horizontal)
        row: dict[str, object] = {"rotor": rotor, "weight_n": weight, "best_hover_thrust_n": best, "one_pair_thrust_n": one_pair,
               "level_hover": rotor == 0 or rotor >= 3, "turn_from_level_deg": 90.0 if rotor in (1, 2) else 0.0,
               "braking_force_n": horizontal, "braking_mps2": decel, "stop_m": distance, "stop_s": time_s}
        if rotor > 0:
            authority = tuple(torque_authority_nm(params, rotor, axis) for axis in _AXES)
            row["torque_nm"] = authority
            weak = min(range(3), key=lambda j: authority[j])
            row["weak_axis"] = "xyz"[weak]
            unit = 0.1
            torque = tuple(unit * v for v in _AXES[weak])
            row["tied_n_per_nm"] = abs(tied_force(torque, rotor, params)) / unit
        rows.append(row)
    return rows


def markdown(rows: list[dict]) -> str:
    lines = [("| rotor stopped | hover attitudes | turn from level | up thrust: best / one pair (N) "
             "| torque x / y / z at the landing attitude (N m) | tied force on the weak axis (N per N m) "
             "| braking at 32 m/s, weight held (m/s^2) | stop from 32 m/s (m, s) |"),
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["rotor"] == 0:
            attitudes, torque, tied = "any", "-", "-"
        else:
            broken = "zzxxyy"[r["rotor"] - 1]
            attitudes = f"body {broken} horizontal"
            torque = " / ".join(f"{v:.2f}" for v in r["torque_nm"])
            tied = f"{r['tied_n_per_nm']:.1f} ({r['weak_axis']})"
        lines.append(f"| {r['rotor'] or 'none'} | {attitudes} | {r['turn_from_level_deg']:.0f} deg "
                     f"| {r['best_hover_thrust_n']:.1f} / {r['one_pair_thrust_n']:.1f} | {torque} | {tied} "
                     f"| {r['braking_mps2']:.1f} | {r['stop_m']:.1f}, {r['stop_s']:.2f} |")
    return "\n".join(lines)


def main() -> int:
    params = load_airframe("omni-hex")
    assert isinstance(params, OmniHexParams)
    print(markdown(envelope(params)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
