"""The ``hexlink`` command: the companion side (controller, ground-station tools, logs)."""

from __future__ import annotations

from typing import Sequence

from hexlink.cli_support import Subcommand, run_cli

COMMANDS = [
    Subcommand("bench", "sim.bench", "measure controller, plant and closed-loop speed",
               "Measure the median time of a controller step and a plant RK4 step, and the "
               "real-time factor of the in-process closed loop, on this machine."),
    Subcommand("report", "hexlink.report", "numbers and plots from a .tlog (ours or another autopilot's)",
               "Read a telemetry log, compute the trajectory offset against the mission it "
               "holds, and draw the path, offset, attitude and motor thrusts."),
]


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli("hexlink", "hexlink: MAVLink companion controller for hexrotors.", COMMANDS, argv)


if __name__ == "__main__":
    raise SystemExit(main())
