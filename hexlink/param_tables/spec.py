"""One parameter's description (:class:`ParamSpec`) and how a gain's default is read."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ParamSpec", "gain_default"]


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: its name, where it goes, its range and its meaning.

    Attributes
    ----------
    name : str
        The ``param_id``, at most 16 characters.
    group : str
        ``"locomotion"``, ``"lelkov"``, ``"path"``, ``"lyapunov"``, ``"px4"``, ``"geometric"``,
        ``"mission"`` or ``"system"`` (the last two are served for every airframe).
    field : str or None
        The gains dataclass field it sets (None for mission settings).
    index : int or None
        For a per-axis field (a 3-tuple), the axis this parameter sets.
    default : float
        In the parameter's own unit (``unit``).
    minimum, maximum : float
        Inclusive range in the same unit.
    unit : str
        As a ground station should show it.
    description : str
        One line.
    integer : bool
        Only whole numbers are accepted.
    degrees : bool
        Shown in degrees (or deg/s), handed to the controller in radians.
    zero_is_none : bool
        0 stands for the field's ``None`` (used by ``LOC_RATE_TAU``).
    """

    name: str
    group: str
    field: str | None
    default: float
    minimum: float
    maximum: float
    unit: str
    description: str
    integer: bool = False
    degrees: bool = False
    zero_is_none: bool = False
    index: int | None = None

    def problem(self, value: float) -> str | None:
        """Why ``value`` cannot be set (one sentence), or None when it can."""
        if not math.isfinite(value):
            return f"{self.name} cannot be set to {value}: it must be a finite number"
        if not self.minimum <= value <= self.maximum:
            return (f"{self.name} cannot be set to {value:g}: its range is "
                    f"{self.minimum:g} to {self.maximum:g} {self.unit}".rstrip())
        if self.integer and value != math.floor(value):
            return f"{self.name} cannot be set to {value:g}: it takes whole numbers only"
        return None


def gain_default(gains: object, field: str, degrees: bool = False, index: int | None = None) -> float:
    """The default of ``field`` in ``gains`` in the parameter's unit (degrees when ``degrees``);
    0 for a ``None`` field, NaN for a field the gains no longer have."""
    value = getattr(gains, field, math.nan)  # NaN: a field the gains no longer have
    if index is not None and isinstance(value, tuple):
        value = value[index]
    if value is None:
        return 0.0
    value = float(value)
    return math.degrees(value) if degrees else value
