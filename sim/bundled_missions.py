"""Where the bundled missions are, in a checkout and in an installed hexlink.

``hexsim failures``, the paper table (``python -m sim.paper_table``) and the turbulence
table fly missions that ship with hexlink (``missions/*.plan``: seed 000's five tests, seed
001's mission, our own). In a checkout, or an editable install, they are read from the
checkout's ``missions/`` (the files the README's commands name). An installed hexlink has no
checkout beside it: the build copies them into the ``sim`` package as ``sim/missions/``
(setup.py's ``build_py``), so those commands work from a wheel too.
"""

from __future__ import annotations

from pathlib import Path

from hexlink.errors import UserError

__all__ = ["PACKAGED_DIR_NAME", "missions_dir"]

PACKAGED_DIR_NAME = "missions"
"""The directory, inside the installed ``sim`` package, the build copies the missions into."""

_CHECKOUT = Path(__file__).resolve().parents[1] / "missions"
_PACKAGED = Path(__file__).resolve().parent / PACKAGED_DIR_NAME
_PROBE = "seed000_test2.plan"  # a file every copy holds


def missions_dir() -> Path:
    """The directory of the bundled missions: the checkout's, else the installed copy;
    :class:`UserError` when neither is there (a broken install)."""
    for candidate in (_CHECKOUT, _PACKAGED):
        if (candidate / _PROBE).is_file():
            return candidate
    raise UserError(f"hexlink's bundled missions are missing (looked in {_CHECKOUT} and {_PACKAGED}): "
                    "reinstall hexlink from its source")
