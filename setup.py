"""Build hook: compiles hexlink's control laws (and the plants' physics) to C with mypyc.

The controllers are plain-float Python written out per axis; in CPython one step of
``path`` costs about 15 us, over the 10 us target. mypyc turns the same typed source into
a C extension (unboxed floats, direct calls), so nothing is written twice and the
interpreted source stays the reference that the tests check the build against
(``tests/test_compiled_build.py``).

No compilation, and the plain source is what runs, when:

* the install is editable (``pip install -e .``): edits to a control law must take effect
  without a rebuild, and a stale extension would silently shadow them;
* ``HEXLINK_COMPILE=0`` is set (for instance on a machine without a C compiler);
* mypyc cannot be imported.

``hexlink bench`` says which build it measured.
"""

from __future__ import annotations

import os
import sys

from setuptools import setup
from setuptools.command.build_ext import build_ext
from setuptools.errors import CCompilerError, CompileError, ExecError, LinkError, PlatformError

# The pure control laws and what they call at 250 Hz, and the planar plant's physics.
# Nothing here may do I/O; everything here is checked against its source by
# tests/test_compiled_build.py.
COMPILED_MODULES = [
    "hexlink/geometry.py",
    "hexlink/state.py",
    "hexlink/pickling.py",
    "hexlink/control/backstepping.py",
    "hexlink/control/mixer.py",
    "hexlink/control/route.py",
    "hexlink/control/arrival.py",
    "hexlink/control/trajectory.py",
    "hexlink/control/path.py",
    "hexlink/control/planar.py",
    "hexlink/control/lyapunov.py",
    "hexlink/control/omni_allocation.py",
    "hexlink/control/omni.py",
    # The plants' physics: the 1 kHz inner loop of hexsim run and the SITL plant.
    "sim/integrate.py",
    "sim/motors.py",
    "sim/wind.py",
    "sim/planar_hex.py",
    "sim/omni_hex.py",
]


# setuptools commands that build extensions; metadata-only runs (dist_info, egg_info) skip
# mypyc's type check and code generation.
_BUILD_COMMANDS = {"bdist_wheel", "build", "build_ext", "install"}


def _wants_compiled_build() -> bool:
    if os.environ.get("HEXLINK_COMPILE", "1").strip() == "0":
        return False
    # setuptools' PEP 660 hook runs this file with the editable_wheel command.
    return "editable_wheel" not in sys.argv and not _BUILD_COMMANDS.isdisjoint(sys.argv)


def _ext_modules() -> list:
    if not _wants_compiled_build():
        return []
    try:
        from mypyc.build import mypycify
    except ImportError:
        print("hexlink: mypyc not available, installing the control laws uncompiled", file=sys.stderr)
        return []
    extensions = mypycify(COMPILED_MODULES, opt_level="3", debug_level="0")
    for extension in extensions:
        # Fused multiply-add would round differently from the interpreter (aarch64 has it
        # by default): compiled and interpreted steps must agree to the last bit.
        extension.extra_compile_args = [*extension.extra_compile_args, "-ffp-contract=off"]
    return extensions


class _BuildExt(build_ext):
    """build_ext that says how to install anyway when the C compiler is missing or fails."""

    def run(self) -> None:
        try:
            super().run()
        except (CCompilerError, CompileError, ExecError, LinkError, PlatformError) as exc:
            raise SystemExit(
                f"hexlink: compiling the control laws with mypyc failed ({exc}). Install gcc and "
                "the Python headers, or set HEXLINK_COMPILE=0 to install them uncompiled."
            ) from exc


setup(ext_modules=_ext_modules(), cmdclass={"build_ext": _BuildExt})
