"""Where this installation's console scripts are, for code that starts them as processes.

The SITL launcher starts ``hexsim plant``, the golden-log recorder and the tests start
``hexlink`` and ``hexsim``: each must run the build this process imports (the installed,
compiled one under CI), not whatever a checkout on the path holds.
"""

from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["console_command", "say"]


def console_command(script: str, module: str) -> list[str]:
    """The command line that starts console script ``script`` (``hexlink``, ``hexsim``) in a
    new process: the one installed beside this interpreter, or ``python -m module`` where
    there is none. Not ``-m`` always: run from a checkout, that imports the checkout's
    packages instead of the installed ones this process uses."""
    exe = Path(sys.executable).with_name(script)
    return [str(exe)] if exe.exists() else [sys.executable, "-m", module]


def say(line: str) -> None:
    """``line`` on stderr in one write: pairs of a fleet share their parent's stderr, and a
    line written in two pieces (text, then newline: print's way when stderr is unbuffered)
    can be cut in two by another process's line."""
    sys.stderr.write(line + "\n")
    sys.stderr.flush()
