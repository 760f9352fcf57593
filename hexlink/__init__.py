"""hexlink: a MAVLink companion controller for hexrotors.

The package holds everything that would run on the drone's own computer: airframe data,
frame conversions, the control laws of the two seed papers, mission handling and (later)
the MAVLink links. It never imports :mod:`sim`, which stands in for the physical world.
"""

# The one place the version is written: pyproject.toml reads it (tests/test_packaging.py).
__version__ = "0.1.0"
