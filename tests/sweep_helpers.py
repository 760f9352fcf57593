"""What the sweep and tune tests share: a one-second mission, and run functions that the
pool's spawned workers import by name (so they live in a module, not in a test)."""

from __future__ import annotations

import os
from pathlib import Path

from sim.sweep_pool import RunTask, fly_task

# A 1.5 m climb and a 2 m hop north (about 4 s of flight): the shortest real mission.
HOP = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t55.811\t37.5\t180\t1
1\t0\t3\t16\t0\t0\t0\t0\t55.811\t37.5\t1.5\t1
2\t0\t3\t16\t0\t0\t0\t0\t55.811018\t37.5\t1.5\t1
"""


def hop_mission(folder: Path, name: str = "hop.waypoints") -> str:
    path = folder / name
    path.write_text(HOP)
    return str(path)


def die_on_lelkov(task: RunTask) -> dict:
    """Kill the worker process on every lelkov run (a crash no exception handler sees)."""
    if "controller=lelkov" in task.key:
        os._exit(3)
    return fly_task(task)


class DieOnceThenFly:
    """Kill the worker on the first run whose key holds ``marker`` (once: a file under
    ``folder`` remembers it), fly every other run (a worker lost mid-sweep)."""

    def __init__(self, folder: str, marker: str):
        self.folder, self.marker = folder, marker

    def __call__(self, task: RunTask) -> dict:
        flag = Path(self.folder) / "died"
        if self.marker in task.key:
            try:
                flag.open("x").close()
            except FileExistsError:
                pass
            else:
                os._exit(3)
        return fly_task(task)


def imports_before_flying(task: RunTask) -> dict:
    """Which of a flight's imports the worker already had when this task reached it (a
    worker forked from the preloaded fork server has them all), then the flight."""
    import sys

    had = {name: name in sys.modules for name in ("sim.run_options", "sim.closed_loop", "numpy.random")}
    return {**fly_task(task), "had": had, "pid": os.getpid()}
