"""Airframe parameters, loaded from the TOML files in ``hexlink/airframes``.

Two kinds exist, one per seed paper:

* ``planar-hex``: the planar hexrotor of seed 000 (six upward rotors, 60 deg apart).
* ``omni-hex``: the fully actuated hexarotor of seed 001 (six fixed reversible rotors on
  the body axes).

Parameters are frozen dataclasses in SI units. They are values: the controller's model and
the plant's truth are two instances, which is how model mismatch is studied
(:func:`dataclasses.replace` a scaled copy into the plant).
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Union

from hexlink.errors import HexlinkError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on 3.10 only
    import tomli as tomllib

__all__ = [
    "AIRFRAME_NAMES",
    "Airframe",
    "AirframeError",
    "OmniHexParams",
    "PlanarHexParams",
    "load_airframe",
]

AIRFRAME_NAMES = ("planar-hex", "omni-hex")


class AirframeError(HexlinkError, ValueError):
    """An airframe name or file that cannot be used; the message is one sentence."""


@dataclass(frozen=True)
class PlanarHexParams:
    """Seed 000, Section 4 (plus k_T and thrust limits from DESIGN.md section 5).

    Motors sit at azimuth 30 deg + 60 deg * (i - 1) from the nose towards the right wing,
    which is the geometry of eq. 34. Odd motors give +k_r N m of yaw torque per newton.
    """

    mass_kg: float = 6.0
    arm_m: float = 0.3
    yaw_moment_arm_m: float = 0.08
    inertia_x_kgm2: float = 0.02
    inertia_y_kgm2: float = 0.02
    inertia_z_kgm2: float = 0.03
    rotor_inertia_kgm2: float = 3.06e-5
    gravity_mps2: float = 9.81
    air_density_kgpm3: float = 1.2
    area_x_m2: float = 0.03
    area_y_m2: float = 0.026
    area_z_m2: float = 0.0585
    area_moment_m2: float = 0.04
    force_coeff_x: float = -0.8
    force_coeff_y: float = -0.8
    force_coeff_z: float = -0.12
    moment_coeff_x: float = -0.05
    moment_coeff_y: float = -0.05
    moment_coeff_z: float = -0.02
    thrust_coeff_n_per_radps2: float = 3.92e-5
    thrust_min_n: float = 0.0
    thrust_max_n: float = 25.0
    kind: str = "planar-hex"
    name: str = "planar hexrotor (seed 000)"

    @property
    def hover_thrust_n(self) -> float:
        """Thrust per motor that holds the vehicle still: m g / 6."""
        return self.mass_kg * self.gravity_mps2 / 6.0


@dataclass(frozen=True)
class OmniHexParams:
    """Seed 001, Section 4. Rotor axes and arms: DESIGN.md section 5 (recovered from eq. 8)."""

    mass_kg: float = 0.5
    inertia_x_kgm2: float = 0.01
    inertia_y_kgm2: float = 0.01
    inertia_z_kgm2: float = 0.01
    arm_m: float = 0.25
    gravity_mps2: float = 9.81
    thrust_coeff: float = 2.5e-5
    torque_coeff: float = 5.0e-7
    thrust_min_n: float = -6.0
    thrust_max_n: float = 6.0
    kind: str = "omni-hex"
    name: str = "fully actuated non-planar hexarotor (seed 001)"


Airframe = Union[PlanarHexParams, OmniHexParams]  # noqa: UP007 - a runtime alias on 3.10 too

_CLASSES = {"planar-hex": PlanarHexParams, "omni-hex": OmniHexParams}


def _flatten(table: dict) -> dict:
    flat: dict = {}
    for key, value in table.items():
        if isinstance(value, dict):
            flat.update(_flatten(value))
        else:
            flat[key] = value
    return flat


def load_airframe(name_or_path: str | Path) -> Airframe:
    """Load a bundled airframe by name (``planar-hex``, ``omni-hex``) or a TOML file by path.

    Raises :class:`AirframeError` with one sentence for an unknown name, an unreadable file,
    an unknown key or a non-positive mass.
    """
    text = _read_airframe_text(str(name_or_path))
    try:
        data = _flatten(tomllib.loads(text))
    except tomllib.TOMLDecodeError as exc:
        raise AirframeError(f"airframe file {name_or_path} is not valid TOML: {exc}") from None
    kind = data.get("kind")
    cls = _CLASSES.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise AirframeError(
            f"airframe {name_or_path} has kind {kind!r}; expected one of {', '.join(_CLASSES)}"
        )
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise AirframeError(f"airframe {name_or_path} has unknown keys: {', '.join(unknown)}")
    params = cls(**data)
    if not params.mass_kg > 0.0:
        raise AirframeError(f"airframe {name_or_path} needs a positive mass_kg")
    return params


def _read_airframe_text(name_or_path: str) -> str:
    if name_or_path in AIRFRAME_NAMES:
        return resources.files("hexlink").joinpath(f"airframes/{name_or_path}.toml").read_text()
    path = Path(name_or_path)
    if path.suffix == ".toml":
        try:
            return path.read_text()
        except OSError as exc:
            raise AirframeError(f"cannot read airframe file {path}: {exc.strerror}") from None
    raise AirframeError(
        f"unknown airframe {name_or_path!r}; choose {' or '.join(AIRFRAME_NAMES)} "
        "or give a path to a .toml file"
    )
