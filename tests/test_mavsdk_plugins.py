"""Every MAVSDK plugin call of the catalogue (tests/mavsdk_plugins.py) against one SITL pair.

One ``hexlink sitl --lockstep --speed 10`` and one MAVSDK System serve the whole module (a
module-scoped session); each probe is its own test, in the catalogue's order (on the
ground, then arm, take off, offboard, goto, orbit, hold, mission, return, land, logs), so a
failure names the call. A probe of a feature still being built (``pending``) is skipped
with the helper's name. The README's table is the catalogue's, checked here too.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

pytest.importorskip("mavsdk", reason="MAVSDK (pip install mavsdk>=4) is not installed")

from mavsdk_plugins import CATALOGUE, LISTENED, markdown
from mavsdk_session import open_session

README = Path(__file__).resolve().parent.parent / "README.md"


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    s = open_session(tmp_path_factory.mktemp("mavsdk-plugins"), tuple(LISTENED))
    try:
        yield s
    finally:
        s.close()


def _params() -> list:
    skip = {p.pending: pytest.mark.skip(reason=f"pending: the {p.pending} helper is building it")
            for p in CATALOGUE if p.pending}
    return [pytest.param(p, id=p.id, marks=[skip[p.pending]] if p.pending else []) for p in CATALOGUE]


@pytest.mark.parametrize("probe", _params())
def test_plugin_call(session, probe):
    assert session.run(probe.run(session), probe.timeout_s) == probe.answer


def test_the_readme_table_is_the_catalogues():
    text = README.read_text()
    found = re.search(r"<!-- mavsdk-plugins table -->\n(.*?)\n<!-- end -->", text, re.DOTALL)
    assert found, "README.md has no MAVSDK plugin table between its markers"
    assert found.group(1).strip() == markdown().strip(), "regenerate it: python tests/mavsdk_plugins.py --markdown"
