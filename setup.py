"""Build hook: compiles hexlink's control laws (and the plants' physics) to C with mypyc.

The controllers are plain-float Python written out per axis; in CPython one step of
``path`` costs about 15 us, over the 10 us target. mypyc turns the same typed source into
a C extension (unboxed floats, direct calls), so nothing is written twice and the
interpreted source stays the reference that the tests check the build against
(``tests/test_compiled_build.py``).

Whether to compile is decided when ``build_ext`` runs, from ``HEXLINK_COMPILE``:

* ``1``: compile, and fail if that is impossible (no mypyc, no C compiler); in an
  editable install the extensions are written beside the sources and shadow them until
  deleted;
* ``0``: never compile; the plain source is what runs;
* unset or ``auto``: compile unless the install is editable (``pip install -e .``: edits to
  a control law must take effect without a rebuild, and a stale extension would silently
  shadow them) or mypyc cannot be imported, in which case the source is installed, saying so.

Only ``build_ext`` calls mypyc (type check and C generation), so metadata-only runs
(``egg_info``, ``dist_info``, pip's dependency resolution) never do. ``hexlink bench`` says
which build it measured.
"""

from __future__ import annotations

import os
import sys
from importlib.machinery import EXTENSION_SUFFIXES
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from setuptools.command.build_py import build_py
from setuptools.errors import CCompilerError, CompileError, ExecError, LinkError, PlatformError

# The pure control laws and what they call at 250 Hz, and the plants' physics.
# Nothing here may do I/O; everything here is checked against its source by
# tests/test_compiled_build.py.
COMPILED_MODULES = [
    "hexlink/geometry.py",
    "hexlink/state.py",
    "hexlink/measurements.py",
    "hexlink/pickling.py",
    "hexlink/control/backstepping.py",
    "hexlink/control/mixer.py",
    "hexlink/control/route.py",
    "hexlink/control/arrival.py",
    "hexlink/control/trajectory.py",
    "hexlink/control/path.py",
    "hexlink/control/planar.py",
    "hexlink/control/stabilize.py",
    "hexlink/control/px4_gains.py",
    "hexlink/control/px4_trajectory.py",
    "hexlink/control/px4_cascade.py",
    "hexlink/control/px4.py",
    "hexlink/control/lyapunov.py",
    "hexlink/control/omni_allocation.py",
    "hexlink/control/attitude_shaper.py",
    "hexlink/control/geometric.py",
    "hexlink/control/omni.py",
    # Fault-tolerant allocation (issue 12): 250 Hz once a rotor failure is believed; the
    # ACAI (numpy, once per failure) only because all of hexlink.control goes together.
    "hexlink/control/box_lsq.py",
    "hexlink/control/fault_allocation.py",
    "hexlink/control/omni_fault.py",
    "hexlink/control/omni_fault_guidance.py",
    "hexlink/control/controllability.py",
    "hexlink/control/fault_memory.py",
    "hexlink/control/fault_settings.py",
    "hexlink/control/rotor_prediction.py",
    "hexlink/control/fault_wind.py",
    "hexlink/control/fault_detection.py",
    "hexlink/control/fault_tolerance.py",
    "hexlink/control/spinning.py",
    # The navigation filter (issue 13): 250 Hz in the estimate-mode loop. Its settings and
    # its benchmark stay interpreted (read once; timing code).
    "hexlink/estimation/nominal.py",
    "hexlink/estimation/covariance.py",
    "hexlink/estimation/memory.py",
    "hexlink/estimation/propagation.py",
    "hexlink/estimation/delay.py",
    "hexlink/estimation/fusion.py",
    "hexlink/estimation/health.py",
    "hexlink/estimation/filter.py",
    # The plants' physics: the 1 kHz inner loop of hexsim run and the SITL plant.
    "sim/integrate.py",
    "sim/motors.py",
    "sim/turbulence.py",
    "sim/wind.py",
    "sim/planar_hex.py",
    "sim/omni_hex.py",
    "sim/rotors.py",
    "sim/plant_model.py",
    # The sensor models and their link codecs (issue 13): every control step.
    "hexlink/atmosphere.py",
    "hexlink/sensor_link.py",
    "sim/imu_interval.py",
    "sim/sensors.py",
    # The estimate's errors against the truth: every control step of an estimate-mode run.
    "sim/estimate_errors.py",
    # The plant link's codec and the plant's outbox and timers: both processes of the
    # lockstep pair run them for every state (issue 13's lockstep speed).
    "hexlink/message_layout.py",
    "hexlink/frame_packers.py",
    "hexlink/plant_link.py",
    "hexlink/companion/plant_intake.py",
    "sim/plant_packets.py",
    "sim/plant_timing.py",
    # The glue both processes of the lockstep pair run for every state (issue 13's lockstep
    # speed: interpreted, it was about 70 % of their CPU): the UDP link, the companion's core
    # and loop, the vehicle state machine, the flight judge and the plant's server.
    "hexlink/link.py",
    "hexlink/controllers.py",
    "hexlink/companion/clock.py",
    "hexlink/companion/controller_slot.py",
    "hexlink/companion/core.py",
    "hexlink/companion/flight_log.py",
    "hexlink/companion/flood.py",
    "hexlink/companion/ground_stations.py",
    "hexlink/companion/injections.py",
    "hexlink/companion/loop.py",
    "hexlink/companion/pacing.py",
    "hexlink/companion/plant_answers.py",
    "hexlink/vehicle/battery_guard.py",
    "hexlink/vehicle/battery_monitor.py",
    "hexlink/vehicle/commander.py",
    "hexlink/vehicle/facade.py",
    "hexlink/vehicle/fence_guard.py",
    "hexlink/vehicle/follow_me.py",
    "hexlink/vehicle/follow_target.py",
    "hexlink/vehicle/geofence.py",
    "hexlink/vehicle/guided.py",
    "hexlink/vehicle/land_detector.py",
    "hexlink/vehicle/link_loss.py",
    "hexlink/vehicle/maintenance.py",
    "hexlink/vehicle/manual.py",
    "hexlink/vehicle/navigation_health.py",
    "hexlink/vehicle/navigator.py",
    "hexlink/vehicle/offboard.py",
    "hexlink/vehicle/outbox.py",
    "hexlink/vehicle/reporter.py",
    "hexlink/vehicle/runner_commands.py",
    "hexlink/vehicle/state_watch.py",
    "sim/flight_judge.py",
    "sim/plant.py",
    "sim/plant_pairing.py",
    "sim/plant_injections.py",
    "sim/plant_counters.py",
    # The battery (issue 15): advanced every control period of the plant.
    "sim/battery.py",
]

FIRST_GLUE_MODULE = "hexlink/link.py"
"""Where COMPILED_MODULES's second group (the lockstep glue) begins."""


def should_compile(setting: str | None, *, editable: bool, mypyc_importable: bool) -> bool:
    """The decision described in the module docstring; a bad setting or an impossible
    ``HEXLINK_COMPILE=1`` stops the build with one sentence."""
    value = (setting or "auto").strip().lower()
    if value == "0":
        print("hexlink: HEXLINK_COMPILE=0, installing the control laws uncompiled", file=sys.stderr)
        return False
    if value == "1":
        if not mypyc_importable:
            raise SystemExit("hexlink: HEXLINK_COMPILE=1 but mypyc (part of mypy) cannot be "
                             "imported: install mypy, or set HEXLINK_COMPILE=0.")
        return True
    if value != "auto":
        raise SystemExit(f"hexlink: HEXLINK_COMPILE must be 1, 0 or auto, not {setting!r}.")
    if editable:
        print("hexlink: editable install, the control laws run from their source (uncompiled)",
              file=sys.stderr)
        return False
    if not mypyc_importable:
        print("hexlink: mypyc not available, installing the control laws uncompiled", file=sys.stderr)
        return False
    return True


def _mypyc_importable() -> bool:
    try:
        import mypyc.build  # noqa: F401
    except ImportError:
        return False
    return True


class _BuildExt(build_ext):
    """build_ext that decides whether to compile, runs mypyc only then, and says how to
    install anyway when the C compiler is missing or fails.

    ``ext_modules`` holds a placeholder so that setuptools runs this command at all; it is
    replaced here by mypyc's extensions, or by nothing.
    """

    def run(self) -> None:
        editable = bool(self.editable_mode or self.inplace)
        if not should_compile(os.environ.get("HEXLINK_COMPILE"), editable=editable,
                              mypyc_importable=_mypyc_importable()):
            self._build_nothing()
            return
        from mypyc.build import mypycify

        # Two groups, two shared libraries (mypyc's separate compilation, native calls
        # between them): the control laws, filter and physics, and the lockstep glue, so
        # that their C (tens of megabytes) compiles on two cores side by side.
        glue = COMPILED_MODULES.index(FIRST_GLUE_MODULE)
        groups = [(COMPILED_MODULES[:glue], "hexlink_laws"), (COMPILED_MODULES[glue:], "hexlink_glue")]
        extensions = mypycify(COMPILED_MODULES, opt_level="3", debug_level="0", separate=groups)
        for extension in extensions:
            # Fused multiply-add would round differently from the interpreter (aarch64 has it
            # by default): compiled and interpreted steps must agree to the last bit.
            extension.extra_compile_args = [*extension.extra_compile_args, "-ffp-contract=off"]
        self.distribution.ext_modules = extensions
        # This command was finalized over the placeholder, and setuptools annotates each
        # extension as it finalizes: finalize it again over the real list, keeping the two
        # flags that editable_wheel and bdist_wheel set on it directly.
        inplace, editable_mode = self.inplace, self.editable_mode
        self.distribution.reinitialize_command(self)
        self.inplace, self.editable_mode = inplace, editable_mode
        self.ensure_finalized()
        if not self.parallel:
            self.parallel = 2  # the two groups side by side (after the re-finalizing, which resets it)
        self._remove_stale_extensions(keep={
            os.path.abspath(os.path.join(self.build_lib, self.get_ext_filename(self.get_ext_fullname(ext.name))))
            for ext in self.extensions})
        try:
            super().run()
        except (CCompilerError, CompileError, ExecError, LinkError, PlatformError) as exc:
            raise SystemExit(
                f"hexlink: compiling the control laws with mypyc failed ({exc}). Install gcc and "
                "the Python headers, or set HEXLINK_COMPILE=0 to install them uncompiled."
            ) from exc

    def _remove_stale_extensions(self, keep: set[str]) -> None:
        """Delete the extensions of an earlier build that this one does not make: the build
        directory is reused between installs, and whatever it holds is installed."""
        stale = [path for path in Path(self.build_lib).rglob("*")
                 if path.name.endswith(tuple(EXTENSION_SUFFIXES)) and os.path.abspath(path) not in keep]
        for path in stale:
            path.unlink()
        if stale:
            print(f"hexlink: removed {len(stale)} compiled module(s) that an earlier build left in "
                  f"{self.build_lib}", file=sys.stderr)

    def _build_nothing(self) -> None:
        self.extensions = []
        self.distribution.ext_modules = []
        self._remove_stale_extensions(keep=set())
        # bdist_wheel tagged the wheel for this platform before the build, because of the
        # placeholder; with nothing compiled it is pure Python after all.
        wheel = self.distribution.get_command_obj("bdist_wheel", create=False)
        if wheel is not None:
            wheel.root_is_pure = True


class _BuildPy(build_py):
    """build_py that also copies the bundled missions (``missions/*.plan``, ``*.waypoints``
    and ``missions/random/``) into the built ``sim`` package as ``sim/missions/``: an
    installed hexlink has no checkout beside it, and ``hexsim failures`` and the paper and
    turbulence tables fly them (:mod:`sim.bundled_missions`). An editable install reads the
    checkout's own."""

    def run(self) -> None:
        super().run()
        if self.editable_mode:
            return
        source = Path(__file__).resolve().parent / "missions"
        target = Path(self.build_lib) / "sim" / "missions"
        files = [p for pattern in ("*.plan", "*.waypoints", "random/*.plan") for p in sorted(source.glob(pattern))]
        for path in files:
            destination = target / path.relative_to(source)
            destination.parent.mkdir(parents=True, exist_ok=True)
            self.copy_file(str(path), str(destination))


setup(ext_modules=[Extension("hexlink._compiled_by_build_ext", sources=[])],
      cmdclass={"build_ext": _BuildExt, "build_py": _BuildPy})
