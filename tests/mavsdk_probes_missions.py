"""The catalogue's probes from the missions on (tests/mavsdk_plugins.py): Mission and
MissionRaw (a bundled QGroundControl plan), the return and the landing, then LogFiles,
Shell and the calls that end a session. In the order the session runs them, after
tests/mavsdk_probes_flight.py's.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

from mavsdk_probe import Probe, registrar
from mavsdk_session import OLD_LOG_BYTES, TAKEOFF_M, Session, answer, first, until

__all__ = ["MISSIONS", "PLAN"]

MISSIONS: list[Probe] = []
probe = registrar(MISSIONS)

PLAN = Path(__file__).resolve().parent / "data" / "mavsdk_plugins.plan"
"""The bundled QGroundControl plan MissionRaw imports: three waypoints 3 m up, a 150 m
inclusion circle about home and one rally point 4 m over home."""


# -- Mission -------------------------------------------------------------------------------

def _plan():
    from mavsdk.plugins.mission.mission import MissionItem, MissionPlan

    def item(north_m: float, east_m: float) -> MissionItem:
        lat, lon, _ = Session.global_point(north_m, east_m, TAKEOFF_M)
        return MissionItem(latitude_deg=lat, longitude_deg=lon, relative_altitude_m=TAKEOFF_M, speed_m_s=2.0,
                           is_fly_through=True, acceptance_radius_m=0.5)

    return MissionPlan([item(6.0, 0.0), item(3.0, 0.0), item(0.0, 0.0)])


@probe("Mission", "upload_mission(three waypoints)", does="MISSION_COUNT, MISSION_REQUEST_INT, ACK ACCEPTED")
async def mission_upload(s) -> str:
    return await answer(s.mission.upload_mission(_plan()))


@probe("Mission", "download_mission()", does="the three waypoints back within 1e-7 deg")
async def mission_download(s) -> str:
    result = await answer(s.mission.download_mission())
    back = (await s.mission.download_mission()).mission_items
    sent = _plan().mission_items
    assert len(back) == 3 and all(abs(a.latitude_deg - b.latitude_deg) < 1e-7 and
                                  abs(a.relative_altitude_m - b.relative_altitude_m) < 1e-3
                                  for a, b in zip(back, sent)), back
    return result


@probe("Mission", "set_return_to_launch_after_mission(False)", does="MAVSDK's own setting (no RTL item on upload)")
async def mission_set_rtl(s) -> str:
    return await answer(s.mission.set_return_to_launch_after_mission(False))


@probe("Mission", "get_return_to_launch_after_mission()", "False")
async def mission_get_rtl(s) -> str:
    return str(await s.mission.get_return_to_launch_after_mission())


@probe("Mission", "start_mission()", does="AUTO.MISSION; mission_progress reaches item 1")
async def mission_start(s) -> str:
    result = await answer(s.mission.start_mission())
    await until("MISSION", 5.0, lambda: s.mode_is("MISSION"))
    await first(s.mission.subscribe_mission_progress(), 20.0, "mission_progress", lambda p: p.current >= 1)
    return result


@probe("Mission", "pause_mission()", does="HOLD, the mission PAUSED")
async def mission_pause(s) -> str:
    result = await answer(s.mission.pause_mission())
    await until("HOLD", 5.0, lambda: s.mode_is("HOLD"))
    return result


@probe("Mission", "set_current_mission_item(2)", does="MISSION_CURRENT 2")
async def mission_current(s) -> str:
    result = await answer(s.mission.set_current_mission_item(2))
    await first(s.mission.subscribe_mission_progress(), 5.0, "mission_progress", lambda p: p.current == 2)
    return result


@probe("Mission", "mission_progress()", "2 of 3", does="MISSION_CURRENT's seq and total")
async def mission_progress(s) -> str:
    p = await s.mission.mission_progress()
    return f"{p.current} of {p.total}"


@probe("Mission", "start_mission(); is_mission_finished()", "True", case="resume",
       does="resumes at item 2 and completes (holds over home)", timeout_s=30.0)
async def mission_finish(s) -> str:
    await s.mission.start_mission()
    await until("is_mission_finished()", 25.0, s.mission.is_mission_finished)
    await until("over home", 10.0, lambda: s.near(0.0, 0.0, -TAKEOFF_M, 0.3, 0.2))
    return str(await s.mission.is_mission_finished())


@probe("Mission", "clear_mission()", does="MISSION_CLEAR_ALL: nothing to download")
async def mission_clear(s) -> str:
    result = await answer(s.mission.clear_mission())
    assert not (await s.mission.download_mission()).mission_items
    return result


# -- MissionRaw ------------------------------------------------------------------------------

@probe("MissionRaw", "import_qgroundcontrol_mission(tests/data/mavsdk_plugins.plan)", "3, 1, 1",
       does="MAVSDK parses the plan itself: mission items, fence items, rally points")
async def raw_import(s) -> str:
    data = await s.mission_raw.import_qgroundcontrol_mission(str(PLAN))
    s.notes["plan"] = data
    return f"{len(data.mission_items)}, {len(data.geofence_items)}, {len(data.rally_items)}"


@probe("MissionRaw", "upload_mission(the plan's items)")
async def raw_upload(s) -> str:
    return await answer(s.mission_raw.upload_mission(s.notes["plan"].mission_items))


@probe("MissionRaw", "download_mission()", does="the same commands and coordinates")
async def raw_download(s) -> str:
    result = await answer(s.mission_raw.download_mission())
    back = await s.mission_raw.download_mission()
    sent = s.notes["plan"].mission_items
    assert [(i.command, i.x, i.y) for i in back] == [(i.command, i.x, i.y) for i in sent], back
    return result


@probe("MissionRaw", "upload_geofence(the plan's circle)", does="mission type FENCE: a 150 m inclusion circle")
async def raw_fence(s) -> str:
    return await answer(s.mission_raw.upload_geofence(s.notes["plan"].geofence_items))


@probe("MissionRaw", "upload_rally_points(the plan's point)", does="mission type RALLY")
async def raw_rally(s) -> str:
    return await answer(s.mission_raw.upload_rally_points(s.notes["plan"].rally_items))


@probe("MissionRaw", "download_geofence()", "1 item")
async def raw_download_fence(s) -> str:
    return f"{len(await s.mission_raw.download_geofence())} item"


@probe("MissionRaw", "download_rallypoints()", "1 item")
async def raw_download_rally(s) -> str:
    return f"{len(await s.mission_raw.download_rallypoints())} item"


async def _collect(stream, into: list) -> None:
    async for value in stream:
        into.append(value)


@probe("MissionRaw", "start_mission()", does="AUTO.MISSION from item 0")
async def raw_start(s) -> str:
    progress: list = []  # subscribed first: the plan's 12 m are flown in a few seconds
    s.notes["raw_progress"] = (progress, asyncio.ensure_future(_collect(s.mission_raw.subscribe_mission_progress(),
                                                                       progress)))
    result = await answer(s.mission_raw.start_mission())
    await until("MISSION", 5.0, lambda: s.mode_is("MISSION"))
    return result


@probe("MissionRaw", "mission_progress()", "arrives", does="MISSION_CURRENT: past item 0 (the total is "
       "MAVSDK's count of its last upload, the rally point's 1 here, whatever the vehicle says)")
async def raw_progress(s) -> str:
    progress, collector = s.notes["raw_progress"]

    async def reached() -> bool:
        return any(p.current >= 1 for p in progress)

    try:
        await until("mission_progress past item 0", 15.0, reached)
    finally:
        collector.cancel()
    return "arrives"


@probe("MissionRaw", "is_mission_finished()", "True", timeout_s=30.0, does="the plan flown to its end")
async def raw_finished(s) -> str:
    await until("is_mission_finished()", 25.0, s.mission_raw.is_mission_finished)
    return str(await s.mission_raw.is_mission_finished())


@probe("MissionRaw", "clear_mission()")
async def raw_clear(s) -> str:
    result = await answer(s.mission_raw.clear_mission())
    await s.geofence.clear_geofence()  # the plan's fence off again (its rally point stays: over home)
    return result


# -- return and land --------------------------------------------------------------------------

@probe("Action", "return_to_launch()", does="AUTO.RTL: climbs to RTL_RETURN_ALT (4 m), flies to the rally "
       "point over home", timeout_s=30.0)
async def action_rtl(s) -> str:
    result = await answer(s.action.return_to_launch())
    await until("RETURN_TO_LAUNCH", 5.0, lambda: s.mode_is("RETURN_TO_LAUNCH"))
    await until("over home", 25.0, lambda: s.horizontally_near(0.0, 0.0, 0.3))
    return result


@probe("Action", "land()", does="AUTO.LAND: down at MPC_LAND_SPEED, landed, disarmed after COM_DISARM_LAND",
       timeout_s=40.0)
async def action_land(s) -> str:
    result = await answer(s.action.land())
    await until("LAND", 5.0, lambda: s.mode_is("LAND"))

    async def disarmed() -> bool:
        return not await s.telemetry.armed()

    await until("landed and disarmed", 35.0, disarmed)
    return result


@probe("Telemetry", "landed_state()", "ON_GROUND", case="landed")
async def telemetry_landed(s) -> str:
    return (await first(s.telemetry.subscribe_landed_state(), 3.0, "landed_state")).name


# -- after the flight ------------------------------------------------------------------------

@probe("LogFiles", "get_entries()", does="LOG_ENTRY for each tlog of the `--log` folder, oldest first")
async def logs_entries(s) -> str:
    result = await answer(s.log_files.get_entries())
    entries = await s.log_files.get_entries()
    assert len(entries) == 2 and entries[0].size_bytes == OLD_LOG_BYTES, entries
    s.notes["entries"] = entries
    return result


@probe("LogFiles", "download_log_file(the earlier log)", does="LOG_REQUEST_DATA: the file, byte for byte",
       timeout_s=30.0)
async def logs_download(s) -> str:
    out = s.log_dir / "downloaded.bin"
    progress = 0.0
    async for _result, step in s.log_files.download_log_file(s.notes["entries"][0], str(out)):
        progress = step.progress
    assert progress == 1.0 and out.read_bytes() == (s.log_dir / "earlier.tlog").read_bytes()
    return "SUCCESS"


@probe("LogFiles", "erase_all_log_files()", does="LOG_ERASE: nothing deleted, a STATUSTEXT says where the "
       "files are", px4="SUCCESS: the logs erased")
async def logs_erase(s) -> str:
    start = len(s.texts)
    result = await answer(s.log_files.erase_all_log_files())
    await s.text_since(start, "Log erase", 5.0)
    assert (s.log_dir / "earlier.tlog").exists()
    return result


@probe("Shell", "send('ver all')", "SUCCESS; no reply", does="SERIAL_CONTROL is not answered",
       px4="SUCCESS; pxh's output comes back in SERIAL_CONTROL")
async def shell_send(s) -> str:
    from mavsdk.plugins.shell.shell import Device

    replies = s.shell.subscribe_receive()
    result = await answer(s.shell.send("ver all", Device.SHELL))
    try:
        await first(replies, 2.0, "shell output")  # PX4's shell answers in well under a second
    except AssertionError:
        return f"{result}; no reply"
    return f"{result}; a reply"


@probe("Action", "terminate()", "UNSUPPORTED", does="DO_FLIGHTTERMINATION is not offered",
       px4="SUCCESS: flight termination, the motors off until reboot")
async def action_terminate(s) -> str:
    return await answer(s.action.terminate())


@probe("Action", "shutdown()", "UNSUPPORTED", does="PREFLIGHT_REBOOT_SHUTDOWN is not offered",
       px4="SUCCESS: the SITL process exits")
async def action_shutdown(s) -> str:
    return await answer(s.action.shutdown())


@probe("Action", "reboot()", "UNSUPPORTED", px4="SUCCESS: the SITL process restarts")
async def action_reboot(s) -> str:
    return await answer(s.action.reboot())
