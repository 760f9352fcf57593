"""Pure control laws: state, command and parameters in, command out.

Nothing in this package knows about MAVLink, sockets or clocks. Controllers that need a
memory (filters, the current waypoint) take it as an argument and return the new one, so
the same code runs in-process, in the companion and in log replay, and gives the same
numbers in all three.
"""

from __future__ import annotations

import importlib
import importlib.machinery
import pkgutil
from collections.abc import Sequence

__all__ = ["build_kind"]


def build_kind(modules: Sequence[str] | None = None) -> str:
    """How the control laws (or the named ``modules``) run here: ``"mypyc"`` (compiled at
    install, see setup.py), ``"interpreted"`` (an editable install or ``HEXLINK_COMPILE=0``),
    or ``"mixed"`` (some modules compiled: a broken install)."""
    names = list(modules) if modules is not None else ["hexlink.geometry", "hexlink.state", "hexlink.pickling"] + [
        f"{__name__}.{info.name}" for info in pkgutil.iter_modules(__path__)]
    suffixes = tuple(importlib.machinery.EXTENSION_SUFFIXES)
    compiled = [str(importlib.import_module(name).__file__).endswith(suffixes) for name in names]
    if all(compiled):
        return "mypyc"
    return "interpreted" if not any(compiled) else "mixed"
