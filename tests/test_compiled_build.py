"""The compiled build of the control laws (setup.py, mypyc) against their source.

``pip install .`` compiles hexlink's control laws; the interpreted source is the reference.
Where the installed build is compiled (CI), the same flights run in this process and in a
second interpreter importing the checkout's source, and every thrust of every control step
must be equal to the last bit. In an editable install both sides are the source and the
comparison is skipped, saying so (unless ``HEXLINK_REQUIRE_COMPILED=1``, as in CI).
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import control_traces
import numpy as np
import pytest

from hexlink.control import build_kind

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent


def _compiled_modules() -> list[str]:
    """setup.py's COMPILED_MODULES as module names (read, not imported: no setuptools here)."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    value = next(node.value for node in tree.body if isinstance(node, ast.Assign)
                 and any(getattr(t, "id", None) == "COMPILED_MODULES" for t in node.targets))
    return [path.removesuffix(".py").replace("/", ".") for path in ast.literal_eval(value)]


def test_the_installed_control_laws_are_all_compiled_or_all_interpreted():
    assert build_kind() in ("mypyc", "interpreted")
    # Everything setup.py compiles goes together: the control package and the planar plant.
    assert build_kind(_compiled_modules()) == build_kind()


def _source_traces(tmp_path: Path) -> np.lib.npyio.NpzFile:
    """control_traces.main() in an interpreter that imports hexlink from the checkout."""
    out = tmp_path / "source.npz"
    # -c puts the working directory first on sys.path: the checkout's hexlink shadows the
    # installed one. PYTHONPATH only adds the tests directory, for control_traces itself.
    env = {**os.environ, "PYTHONPATH": str(TESTS)}
    done = subprocess.run([sys.executable, "-c", "import control_traces; control_traces.main()", str(out)],
                          check=False, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return np.load(out)


def test_compiled_controllers_fly_bit_identical_to_their_source(tmp_path):
    here = build_kind()
    if here != "mypyc":
        # CI sets this: there, an install that silently fell back to the source must fail.
        assert os.environ.get("HEXLINK_REQUIRE_COMPILED") != "1", f"the installed control laws are {here}"
        pytest.skip(f"the installed control laws are {here} (editable install or HEXLINK_COMPILE=0): "
                    "no compiled build to compare")
    source = _source_traces(tmp_path)
    assert str(source["build"]) == "interpreted", "the checkout holds compiled modules (a stale in-place build?)"
    compiled = control_traces.thrust_traces()
    for name, thrusts in compiled.items():
        reference = source[name]
        assert thrusts.shape == reference.shape, f"{name}: {len(thrusts)} control steps, source {len(reference)}"
        differ = np.flatnonzero((thrusts != reference).any(axis=1))
        assert differ.size == 0, (
            f"{name}: first differing control step {differ[0]}: compiled {thrusts[differ[0]].tolist()}, "
            f"source {reference[differ[0]].tolist()}"
        )
