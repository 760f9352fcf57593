"""The ``hexsim`` command: the plant side (in-process runs, later the MAVLink plant)."""

from __future__ import annotations

from collections.abc import Sequence

from hexlink.cli_support import Subcommand, run_cli

COMMANDS = [
    Subcommand("run", "sim.run_command", "fly a mission in-process (plant + controller, no sockets)",
               "Fly a mission file in-process: the plant and a hexlink controller in one loop, "
               "no sockets, as fast as the machine allows. Prints progress and a summary, or "
               "with --json one object on the last line."),
    Subcommand("plant", "sim.plant_command", "serve the plant over MAVLink/UDP (lockstep or real time)"),
]


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli("hexsim", "hexsim: the hexlink plant (physics of the seed papers' hexrotors).", COMMANDS, argv)


if __name__ == "__main__":
    raise SystemExit(main())
