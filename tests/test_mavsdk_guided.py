"""MAVSDK's Offboard plugin tracking a square against the SITL pair (the README's figure).

Every other Offboard, goto and orbit call is one probe of the MAVSDK plugin catalogue
(tests/mavsdk_plugins.py, run by tests/test_mavsdk_plugins.py in one session).
"""

from __future__ import annotations

import pytest

pytest.importorskip("mavsdk", reason="MAVSDK (pip install mavsdk>=4) is not installed")


def test_mavsdk_offboard_tracks_a_5_m_square_at_1_m_s():
    """The README's figure (tests/offboard_square.py) at --speed 2: within 0.5 m of the square."""
    from offboard_square import measure

    assert measure(speed=2.0) < 0.5
