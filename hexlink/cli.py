"""The ``hexlink`` command: the companion side (controller, ground-station tools, logs)."""

from __future__ import annotations

from collections.abc import Sequence

from hexlink.cli_support import Subcommand, run_cli

COMMANDS = [
    Subcommand("bench", "sim.bench", "measure controller, plant and closed-loop speed",
               "Measure the median time of a controller step and a plant RK4 step, and the "
               "real-time factor of the in-process closed loop, on this machine."),
    Subcommand("report", "hexlink.report", "numbers and plots from a .tlog (ours or another autopilot's)",
               "Read a telemetry log, compute the trajectory offset against the mission it "
               "holds, and draw the path, offset, attitude and motor thrusts."),
    Subcommand("replay", "hexlink.replay", "replay a hexlink flight log through its controller and compare"),
    Subcommand("companion", "hexlink.companion.command", "run the companion: plant link, vehicle, controller, GCS link"),
    Subcommand("sitl", "sim.sitl_command", "fly the plant and the companion together (two processes)"),
    Subcommand("mission", "hexlink.gcs_commands", "upload, download or clear the vehicle's mission",
               "Upload a .plan or QGC WPL mission file to the vehicle, download its mission "
               "to a file, or clear it, over MAVLink."),
    Subcommand("arm", "hexlink.gcs_commands", "arm the vehicle over MAVLink"),
    Subcommand("start", "hexlink.gcs_commands", "start or resume the mission (AUTO.MISSION)"),
    Subcommand("hold", "hexlink.gcs_commands", "hold position (AUTO.LOITER)"),
    Subcommand("land", "hexlink.gcs_commands", "land where the vehicle is (NAV_LAND)"),
]


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli("hexlink", "hexlink: MAVLink companion controller for hexrotors.", COMMANDS, argv)


if __name__ == "__main__":
    raise SystemExit(main())
