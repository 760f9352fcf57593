"""The import rules of hexlink and sim (tests/import_rules.py), on the checkout and on
planted trees.

Each rule runs once over the checkout's hexlink/ and sim/ (lazy imports, relative imports
and ``importlib.import_module("...")`` included; ``TYPE_CHECKING`` imports are exempt from
the cycle rule only), and once over a small tree in ``tmp_path`` with one forbidden import
planted, so that each rule is seen to catch what it forbids (and to pass what it allows).
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import import_rules
import pytest
from import_rules import Violation, report

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("hexlink", "sim")


# --- the checkout -------------------------------------------------------------------------


@pytest.mark.parametrize("rule", import_rules.ALL_RULES, ids=lambda rule: rule.__name__)
def test_the_checkout_keeps_the_rule(rule):
    found = rule(ROOT, PACKAGES)
    assert not found, " ".join(rule.__doc__.split()) + "\n" + report(found)


def test_the_checker_sees_the_whole_checkout():
    # A checker that silently read nothing would pass every rule above.
    modules = import_rules.project_modules(ROOT, PACKAGES)
    assert {"hexlink.link", "hexlink.control", "hexlink.mission.items", "sim.plant"} <= set(modules)
    imports = import_rules.collect_imports(ROOT, PACKAGES)
    assert any(imp.importer == "hexlink.link" and imp.target == "socket" for imp in imports)
    assert any(imp.lazy for imp in imports) and any(imp.type_checking for imp in imports)


# --- planted trees ------------------------------------------------------------------------


def plant(root: Path, files: dict[str, str]) -> Path:
    """Write ``files`` (path -> source) under ``root``, with an ``__init__.py`` in every
    package directory that does not get one."""
    for name, source in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(source))
    for name in files:
        for parent in Path(name).parents:
            if parent != Path(".") and not (root / parent / "__init__.py").exists():
                (root / parent / "__init__.py").write_text("")
    return root


def where(found: list[Violation]) -> list[tuple[str, int]]:
    return [(v.path, v.line) for v in found]


def test_a_control_module_importing_the_mission_is_caught(tmp_path):
    root = plant(tmp_path, {
        "hexlink/control/planar.py": """\
            import math
            import numpy as np
            from hexlink.state import VehicleState
            from hexlink.control import route
            from . import mixer
            from hexlink.mission.items import Mission
            """,
        "hexlink/control/route.py": "from ..flight_plan import Waypoint\nfrom ..mission import items\n",
        "hexlink/control/mixer.py": "",
        "hexlink/state.py": "",
        "hexlink/flight_plan.py": "",
        "hexlink/mission/items.py": "",
    })
    found = import_rules.control_imports_outside_contract(root, PACKAGES)
    assert where(found) == [("hexlink/control/planar.py", 6), ("hexlink/control/route.py", 2)]
    assert "hexlink.control.planar imports hexlink.mission.items" in str(found[0])
    assert "hexlink.control imports only" in str(found[0])
    # The relative import resolves to the module it names.
    assert "hexlink.control.route imports hexlink.mission.items" in str(found[1])


def test_a_lazy_import_of_sim_in_hexlink_is_caught_and_a_command_table_is_not(tmp_path):
    root = plant(tmp_path, {
        "hexlink/sitl.py": """\
            def fly():
                import sim.plant
                return sim.plant
            """,
        "hexlink/bench.py": """\
            import importlib
            def load():
                return importlib.import_module("sim.closed_loop")
            """,
        "hexlink/cli.py": 'COMMANDS = [Subcommand("bench", "sim.bench", "measure")]\n',
        "sim/plant.py": "",
        "sim/closed_loop.py": "",
        "sim/bench.py": "import hexlink.cli\n",
    })
    found = import_rules.hexlink_imports_sim(root, PACKAGES)
    assert where(found) == [("hexlink/bench.py", 3), ("hexlink/sitl.py", 2)]
    assert "hexlink.sitl lazily imports sim.plant" in str(found[1])
    assert "hexlink never imports sim" in str(found[1])


def test_a_mission_module_importing_the_link_or_the_vehicle_is_caught(tmp_path):
    root = plant(tmp_path, {
        "hexlink/mission/transfer.py": """\
            from hexlink.mission.items import MissionItem
            from hexlink.link import UdpEndpoint
            """,
        "hexlink/mission/files.py": "def f():\n    from hexlink.vehicle import modes\n",
        "hexlink/mission/items.py": "from hexlink.geometry import geodetic_to_ned\n",
        "hexlink/link.py": "",
        "hexlink/vehicle/modes.py": "",
        "hexlink/geometry.py": "",
    })
    found = import_rules.mission_imports_link_or_vehicle(root, PACKAGES)
    assert where(found) == [("hexlink/mission/files.py", 2), ("hexlink/mission/transfer.py", 2)]
    assert "hexlink.mission.files lazily imports hexlink.vehicle.modes" in str(found[0])


def test_a_library_module_importing_a_cli_module_is_caught(tmp_path):
    root = plant(tmp_path, {
        # CLI modules importing CLI modules: allowed.
        "hexlink/cli.py": "from hexlink.cli_support import run_cli\n",
        "hexlink/cli_support.py": "",
        "hexlink/gcs_commands.py": "from hexlink import cli_support\n",
        "hexlink/companion/command.py": "from hexlink.cli_support import run_cli\n",
        "sim/run_command.py": "from hexlink.cli_support import show_progress\nimport sim.closed_loop\n",
        "sim/cli.py": "",
        # Library modules importing CLI modules: not.
        "hexlink/sitl.py": "from hexlink.cli_support import show_progress\n",
        "hexlink/companion/core.py": "def f():\n    from .command import run\n",
        "sim/closed_loop.py": "import math\nfrom sim import plant_command\n",
        "sim/plant_command.py": "",
    })
    found = import_rules.cli_imported_by_library(root, PACKAGES)
    assert where(found) == [("hexlink/companion/core.py", 2), ("hexlink/sitl.py", 1),
                            ("sim/closed_loop.py", 2)]
    assert "library module hexlink.companion.core lazily imports hexlink.companion.command" in str(found[0])
    assert "sim.closed_loop imports sim.plant_command, a CLI module" in str(found[2])


@pytest.mark.parametrize(("name", "cli"), [
    ("hexlink.cli", True), ("hexlink.cli_support", True), ("hexlink.gcs_commands", True),
    ("sim.cli", True), ("sim.run_command", True), ("hexlink.companion.command", True),
    ("hexlink.replay_command", True), ("hexlink.companion", False), ("hexlink.client", False),
    ("hexlink.commander", False), ("sim.plant", False),
])
def test_which_modules_are_cli_modules(name, cli):
    assert import_rules.is_cli_module(name) is cli


def test_the_log_modules_reaching_the_link_through_other_modules_is_caught(tmp_path):
    root = plant(tmp_path, {
        # tlog -> (lazily) helpers -> link.
        "hexlink/tlog.py": """\
            from hexlink.geometry import quat_to_euler

            def replay(path):
                from hexlink.helpers import decode
                return decode(path)
            """,
        "hexlink/helpers.py": "import struct\nfrom hexlink.link import mavlink\n",
        "hexlink/link.py": "import socket\n",
        "hexlink/geometry.py": "",
        # report -> logs.fmt, whose package __init__ imports the companion.
        "hexlink/report.py": "from hexlink.logs.fmt import table\n",
        "hexlink/logs/__init__.py": "from hexlink.companion.core import run\n",
        "hexlink/logs/fmt.py": "",
        "hexlink/companion/core.py": "",
        # replay and log_preamble keep to the rule.
        "hexlink/replay.py": "from hexlink import tlog\n",
        "hexlink/log_preamble.py": "from hexlink.geometry import quat_to_euler\n",
    })
    found = import_rules.logs_reach_link_or_companion(root, PACKAGES)
    by_source = {str(v).split(": ")[1].split(" loads ")[0]: v for v in found}
    assert sorted(by_source) == ["hexlink.replay", "hexlink.report", "hexlink.tlog"]
    tlog = by_source["hexlink.tlog"]
    assert (tlog.path, tlog.line) == ("hexlink/tlog.py", 4)
    assert ("hexlink.tlog loads hexlink.link: hexlink.tlog -> hexlink.helpers (hexlink/tlog.py:4), "
            "hexlink.helpers -> hexlink.link (hexlink/helpers.py:2)") in str(tlog)
    assert "hexlink.logs -> hexlink.companion.core" in str(by_source["hexlink.report"])
    assert "hexlink.logs.fmt -> hexlink.logs (its package)" in str(by_source["hexlink.report"])
    assert "hexlink.replay -> hexlink.tlog" in str(by_source["hexlink.replay"])


def test_an_import_cycle_is_caught_and_type_checking_imports_are_exempt(tmp_path):
    root = plant(tmp_path, {
        "hexlink/a.py": "from hexlink import b\n",
        "hexlink/b.py": "import math\n\ndef f():\n    import hexlink.a\n",
        # c -> d at run time, d -> c for annotations only: not a cycle.
        "hexlink/c.py": "from hexlink.d import D\n",
        "hexlink/d.py": """\
            from typing import TYPE_CHECKING
            if TYPE_CHECKING:
                from hexlink.c import C
            else:
                import hexlink.geometry
            """,
        "hexlink/geometry.py": "from hexlink import state\n",
        "hexlink/state.py": "import sim.plant\n",
        "sim/plant.py": "from hexlink.geometry import quat\n",
        # A module importing itself (a docstring example run lazily) is not a cycle.
        "hexlink/tlog.py": "def replay():\n    from hexlink.tlog import read\n",
    })
    found = import_rules.import_cycles(root, PACKAGES)
    assert [v.message.split(" (")[0] for v in found] == [
        "import cycle hexlink.a -> hexlink.b -> hexlink.a",
        "import cycle hexlink.geometry -> hexlink.state -> sim.plant -> hexlink.geometry",
    ]
    assert where(found) == [("hexlink/a.py", 1), ("hexlink/geometry.py", 1)]
    assert "(hexlink/a.py:1, hexlink/b.py:4)" in str(found[0])


def test_a_socket_import_outside_the_io_modules_is_caught(tmp_path):
    root = plant(tmp_path, {
        "hexlink/link.py": "import socket\nimport select\n",
        "sim/plant.py": "import selectors\n",
        "hexlink/vehicle.py": "import math\nfrom socket import socket\n",
        "sim/bench.py": "def serve():\n    import asyncio.subprocess\n",
        "hexlink/companion.py": "import select\n",
    })
    found = import_rules.sockets_outside_io_modules(root, PACKAGES)
    assert where(found) == [("hexlink/companion.py", 1), ("hexlink/vehicle.py", 2), ("sim/bench.py", 2)]
    assert "sim.bench lazily imports asyncio.subprocess" in str(found[2])
    assert "only hexlink.link and sim.plant import socket/select/selectors/asyncio" in str(found[0])


def test_a_clean_tree_breaks_no_rule(tmp_path):
    # The planted trees above fail their rule; this one, which keeps them all, must not.
    root = plant(tmp_path, {
        "hexlink/cli.py": 'COMMANDS = [("bench", "sim.bench")]\n',
        "hexlink/control/planar.py": "from hexlink.state import VehicleState\nfrom . import route\n",
        "hexlink/control/route.py": "from hexlink.flight_plan import Waypoint\n",
        "hexlink/flight_plan.py": "from hexlink.state import VehicleState\n",
        "hexlink/state.py": "",
        "hexlink/mission/items.py": "from hexlink.geometry import geodetic_to_ned\n",
        "hexlink/geometry.py": "",
        "hexlink/link.py": "import socket\nfrom hexlink.mission import items\n",
        "hexlink/tlog.py": "from hexlink.mission.items import MissionItem\n",
        "sim/plant.py": "import selectors\nfrom hexlink.link import mavlink\n",
        "sim/run_command.py": "from sim import plant\n",
    })
    found = [v for rule in import_rules.ALL_RULES for v in rule(root, PACKAGES)]
    assert not found, report(found)
