"""Named flight conditions for a sweep's ``condition`` axis (issue 14's comparison table).

A sweep's grid multiplies its axes; the comparison the issue asks for is a list of
conditions, each one setting a few axes at once (noise, wind with turbulence, a heavier
vehicle, slower rotors, flying on the estimate), not their product. The ``condition`` axis
takes the names below, and a cell's condition sets those axes' values as if they were
its own (:meth:`sim.sweep_spec.Cell.settings`): its command line and its seeds follow from
them, so each row's ``command`` flies it again as any other. An axis a condition sets
cannot be swept beside the ``condition`` axis (:func:`set_axes`).

A condition that draws (noise, turbulence, sensor noise) labels its draw by the cell's
``replicate`` axis (0 without one): with ``replicate = 0..9`` each such condition is flown
with ten draws, derived from the sweep seed as every draw is (or, with literal seeds, the
labels themselves), while a condition that draws nothing has the same command line under
every label and is flown once (:func:`sim.sweep.run_sweep`).
"""

from __future__ import annotations

__all__ = ["CONDITIONS", "REPLICATE", "condition_settings", "set_axes"]

REPLICATE = "<replicate>"
"""In a condition's settings: the cell's replicate label (0 without a replicate axis)."""

CONDITIONS: dict[str, tuple[tuple[str, str], ...]] = {
    # The airframe's defaults: its rotor lag, the truth, still air, the model's mass.
    "nominal": (),
    # Seed 000 test 5's noise on the trajectory loop's outputs (planar-hex).
    "noise": (("noise_seed", REPLICATE),),
    # 5 m/s from the west with moderate Dryden turbulence (hexlink bench's windy row).
    "wind_turbulence": (("wind", "0,5,0"), ("turbulence", "moderate"), ("turbulence_seed", REPLICATE)),
    # Seed 001's model mismatch: the plant 10 % heavier, 20 % more inertia than the model.
    "mass_inertia": (("mass_scale", "1.1"), ("inertia_scale", "1.2")),
    # Rotors twice as slow as planar-hex's (0.1 s; the nominal run has the airframe's lag).
    "rotor_lag": (("motor_tau", "0.1"),),
    # The controller flies on the navigation filter's estimate, default sensors.
    "estimate": (("state", "estimate"), ("sensor_seed", REPLICATE)),
}
"""Each condition's axis settings, by axis name (values as the axis writes them)."""


def condition_settings(name: str, replicate: str | None) -> dict[str, str]:
    """The axis values condition ``name`` sets in a cell with replicate label ``replicate``."""
    label = "0" if replicate is None else replicate
    return {axis: (label if value == REPLICATE else value) for axis, value in CONDITIONS[name]}


def set_axes(names: list[str] | tuple[str, ...]) -> list[str]:
    """The axes that any of the conditions ``names`` sets."""
    found: list[str] = []
    for name in names:
        found += [axis for axis, _ in CONDITIONS[name] if axis not in found]
    return found
