"""What pyproject.toml declares against what the code imports, and the one version.

Every third-party module that hexlink/ or sim/ imports (at module level or lazily; not under
``TYPE_CHECKING``, which never runs) must come from a distribution in
``[project.dependencies]``, or from an optional extra that the importing module may need
(``ALLOWED_EXTRAS``); every runtime dependency must be imported by hexlink/ or sim/; and
the tests' own imports must come from the dependencies or the ``test`` extra, which is
what CI installs. Import names map to distribution names through ``DISTRIBUTIONS`` where
they differ, then through the installed distributions' metadata.
"""

from __future__ import annotations

import functools
import importlib.metadata
import re
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import import_rules
import pytest

import hexlink

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent
PACKAGES = ("hexlink", "sim")

# Import name -> distribution, where the two differ and the metadata may not be installed.
DISTRIBUTIONS = {
    "yaml": "pyyaml",
    "typing_extensions": "typing-extensions",
    "google": "protobuf",
    "PIL": "pillow",
    "serial": "pyserial",
    "mypy_extensions": "mypy-extensions",
}
# Optional extra -> the modules of hexlink/ and sim/ that may import what only it provides.
# None may need the test extra: mavsdk, pytest and hypothesis stay in tests/.
ALLOWED_EXTRAS: dict[str, tuple[str, ...]] = {"test": (), "cluster": ("sim.sweep_dask",),
                                              "parquet": ("sim.sweep_rows",)}


def normalize(name: str) -> str:
    """A distribution name as PEP 503 compares them."""
    return re.sub(r"[-_.]+", "-", name).lower()


def requirement_name(requirement: str) -> str:
    """``"numpy>=1.24; python_version < '3.11'"`` -> ``"numpy"``."""
    match = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", requirement)
    assert match, f"unreadable requirement {requirement!r}"
    return normalize(match.group(1))


@functools.cache
def _installed_providers() -> dict[str, list[str]]:
    return dict(importlib.metadata.packages_distributions())  # reads every installed RECORD


def distribution_of(module: str) -> set[str]:
    """The distributions that may provide top-level module ``module``."""
    if module in DISTRIBUTIONS:
        return {normalize(DISTRIBUTIONS[module])}
    installed = _installed_providers().get(module)
    return {normalize(name) for name in installed} if installed else {normalize(module)}


@dataclass(frozen=True)
class Declared:
    dependencies: frozenset[str]
    extras: dict[str, frozenset[str]]


def declared(pyproject_text: str) -> Declared:
    project = tomllib.loads(pyproject_text)["project"]
    return Declared(frozenset(requirement_name(r) for r in project.get("dependencies", [])),
                    {extra: frozenset(requirement_name(r) for r in requirements)
                     for extra, requirements in project.get("optional-dependencies", {}).items()})


def _third_party(module: str, first_party: set[str]) -> bool:
    return module not in sys.stdlib_module_names and module not in first_party


def undeclared_imports(root: Path, package_names, pyproject_text: str,
                       allowed_extras: dict[str, tuple[str, ...]]) -> list[str]:
    """Each run-time import of a third-party module that the importing module may not rely on."""
    decl = declared(pyproject_text)
    problems = []
    for imp in import_rules.collect_imports(root, package_names):
        top = imp.target.split(".")[0]
        if imp.type_checking or not _third_party(top, set(package_names)):
            continue
        dists = distribution_of(top)
        if dists & decl.dependencies:
            continue
        extras = sorted(extra for extra, names in decl.extras.items() if dists & names)
        if any(any(imp.importer == m or imp.importer.startswith(m + ".")
                   for m in allowed_extras.get(extra, ())) for extra in extras):
            continue
        where = (f"only in the optional extra(s) {', '.join(extras)}, which {imp.importer} may not need"
                 if extras else "not declared in pyproject.toml")
        problems.append(f"{imp.path.as_posix()}:{imp.line}: {imp.importer} imports {top} "
                        f"(distribution {'/'.join(sorted(dists))}), {where}")
    return problems


def unused_dependencies(root: Path, package_names, pyproject_text: str) -> list[str]:
    """Each runtime dependency that no module of the packages imports at run time."""
    used: set[str] = set()
    for imp in import_rules.collect_imports(root, package_names):
        top = imp.target.split(".")[0]
        if not imp.type_checking and _third_party(top, set(package_names)):
            used |= distribution_of(top)
    return sorted(declared(pyproject_text).dependencies - used)


# --- the checkout -------------------------------------------------------------------------


def test_every_third_party_import_of_hexlink_and_sim_is_declared():
    problems = undeclared_imports(ROOT, PACKAGES, (ROOT / "pyproject.toml").read_text(), ALLOWED_EXTRAS)
    assert not problems, "\n".join(problems)


def test_every_runtime_dependency_is_imported_by_hexlink_or_sim():
    unused = unused_dependencies(ROOT, PACKAGES, (ROOT / "pyproject.toml").read_text())
    assert not unused, (f"[project.dependencies] lists {', '.join(unused)}, which hexlink/ and "
                        "sim/ never import: move it to the extra that needs it, or drop it")


def test_every_third_party_import_of_the_tests_is_in_the_test_install():
    # tests/ is not a package: its modules import one another by their bare names.
    first_party = {path.stem for path in TESTS.glob("*.py")} | set(PACKAGES)
    decl = declared((ROOT / "pyproject.toml").read_text())
    test_install = decl.dependencies | decl.extras["test"]
    imports = import_rules.collect_imports(ROOT, ("tests",))
    problems = [f"{imp.path.as_posix()}:{imp.line}: imports {imp.target.split('.')[0]}"
                for imp in imports
                if not imp.type_checking and _third_party(imp.target.split(".")[0], first_party)
                and not distribution_of(imp.target.split(".")[0]) & test_install]
    assert not problems, "not in the dependencies nor the test extra:\n" + "\n".join(problems)


def test_the_version_is_written_once_in_the_package():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in project["project"]
    assert "version" in project["project"]["dynamic"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "hexlink.__version__"}


def test_the_installed_version_is_the_package_version():
    assert importlib.metadata.version("hexlink") == hexlink.__version__


# --- planted trees ------------------------------------------------------------------------

PYPROJECT = """\
[project]
name = "demo"
dependencies = ["numpy>=1.24", "PyYAML", "tomli>=2; python_version < '3.11'"]
[project.optional-dependencies]
test = ["pytest", "mavsdk>=4"]
plots = ["matplotlib"]
"""


def plant(root: Path, files: dict[str, str]) -> Path:
    for name, source in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(source))
    return root


def test_an_undeclared_or_extra_only_import_is_caught(tmp_path):
    root = plant(tmp_path, {
        "hexlink/__init__.py": "",
        "hexlink/link.py": """\
            import math
            import numpy as np
            from fastcrc import crc16
            from typing import TYPE_CHECKING
            if TYPE_CHECKING:
                from typing_extensions import Self
            """,
        "hexlink/params.py": "import yaml\nimport tomli\nfrom hexlink import link\nfrom . import link\n",
        "sim/__init__.py": "",
        "sim/check.py": "def run():\n    import mavsdk\n",
        "sim/plots.py": "def draw():\n    import matplotlib.pyplot\n",
    })
    problems = undeclared_imports(root, PACKAGES, PYPROJECT, {"plots": ("sim.plots",)})
    assert problems == [
        ("hexlink/link.py:3: hexlink.link imports fastcrc (distribution fastcrc), "
         "not declared in pyproject.toml"),
        ("sim/check.py:2: sim.check imports mavsdk (distribution mavsdk), "
         "only in the optional extra(s) test, which sim.check may not need"),
    ]
    # Without the grant of the plots extra to sim.plots, its matplotlib import is caught too.
    assert len(undeclared_imports(root, PACKAGES, PYPROJECT, {})) == 3


def test_a_dependency_nothing_imports_is_caught(tmp_path):
    root = plant(tmp_path, {"hexlink/__init__.py": "import numpy\n", "sim/__init__.py": ""})
    assert unused_dependencies(root, PACKAGES, PYPROJECT) == ["pyyaml", "tomli"]


def test_the_bundled_missions_are_found_in_a_checkout_and_when_installed(monkeypatch):
    """hexsim failures and the paper and turbulence tables fly bundled missions: from the
    checkout's missions/ in a checkout, from the copy setup.py's build_py puts in the
    installed sim package otherwise (CI installs hexlink, not editable, so the copy is what
    this test finds there); neither is one sentence."""
    import sim
    import sim.bundled_missions as bundled
    from hexlink.errors import UserError

    found = bundled.missions_dir()
    names = sorted(p.name for p in found.glob("*.plan"))
    assert names == sorted(p.name for p in (ROOT / "missions").glob("*.plan"))
    assert sorted(p.name for p in (found / "random").glob("*.plan")) == sorted(
        p.name for p in (ROOT / "missions" / "random").glob("*.plan"))
    installed = Path(sim.__file__).resolve().parents[1] != ROOT
    assert (found == Path(sim.__file__).resolve().parent / bundled.PACKAGED_DIR_NAME) is installed
    monkeypatch.setattr(bundled, "_CHECKOUT", ROOT / "no-such-dir")
    monkeypatch.setattr(bundled, "_PACKAGED", ROOT / "no-such-dir-either")
    with pytest.raises(UserError, match="bundled missions are missing") as error:
        bundled.missions_dir()
    assert str(error.value).count(". ") == 0
