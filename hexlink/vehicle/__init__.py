"""The vehicle: modes, arming, mission progress and failsafes (see :mod:`hexlink.vehicle.facade`)."""

from hexlink.vehicle.facade import (
    DEFAULT_HOME,
    FORCE_MAGIC,
    HANDLED_MESSAGES,
    Mode,
    Vehicle,
    custom_mode_of,
    mode_of_custom,
)

__all__ = [
    "DEFAULT_HOME",
    "FORCE_MAGIC",
    "HANDLED_MESSAGES",
    "Mode",
    "Vehicle",
    "custom_mode_of",
    "mode_of_custom",
]
