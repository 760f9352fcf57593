"""The plant link's codec, the companion's side: what it reads and writes to the plant.

The plant (``sim/plant.py``, or another simulator speaking PX4's HIL messages) sends one
datagram per state, ODOMETRY then HIL_STATE_QUATERNION; the companion answers each new
state with one HIL_ACTUATOR_CONTROLS stamped with the state's ``time_usec``, and sends a
HEARTBEAT at 1 Hz so that the plant knows where to send (docs/plant-link.md). A rotor
failure a ground station injected travels to the plant as a COMMAND_LONG
MAV_CMD_INJECT_FAILURE addressed to the plant's component, in the datagram of the answer to
a state, before the controls (so that the plant applies it from that state's time); the
plant answers with a COMMAND_ACK and, once the failure is in force, a STATUSTEXT
(:func:`hexlink.failures.rotor_announcement`).

* :func:`state_from_odometry`: ODOMETRY (wire order, :data:`ODOMETRY_LAYOUT`) -> the
  :class:`~hexlink.state.VehicleState` every controller reads;
* :func:`normalized_controls`: motor thrusts (N) -> ``controls[0..5]`` (thrust / thrust_max,
  in the plant's range); :func:`wire_controls` the same rounded to float32, as MAVLink
  carries them (what replay compares with the log);
* :func:`pack_controls`, :func:`pack_plant_heartbeat`: the companion's two messages, packed
  with a pymavlink ``MAVLink`` object's identity and sequence number (the socket loop
  passes its endpoint's; without sockets the core makes a bare system 1, component 1);
* :func:`pack_motor_injection` and :func:`read_motor_injection`: the failure injection,
  :func:`pack_injection_ack` and :func:`read_injection_ack` the plant's answer to it (the
  plant and the companion share them; :data:`PLANT_COMPONENT_ID` is the plant's component).

Pure functions, no sockets (:mod:`hexlink.wire` frames and packs): the companion core and
``hexlink replay`` share them, so a replayed step reads the state and writes the controls
by the very lines the flight did.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from typing import NamedTuple

from hexlink.airframe import Airframe
from hexlink.failures import FAILURE_TYPE_NAMES, MOTOR_FAILURE_TYPES, MOTOR_UNIT, ROTORS
from hexlink.frame_packers import HeadPacker
from hexlink.message_layout import MessageLayout
from hexlink.state import VehicleState
from hexlink.wire import mavlink

__all__ = [
    "COMMAND_ACK_ID",
    "COMMAND_ACK_LAYOUT",
    "COMMAND_LONG_ID",
    "COMMAND_LONG_LAYOUT",
    "CONTROLS_LAYOUT",
    "HIL_STATE_LAYOUT",
    "INJECT_FAILURE",
    "MOTORS",
    "ODOMETRY_ID",
    "ODOMETRY_LAYOUT",
    "PLANT_COMPONENT_ID",
    "MotorInjection",
    "injection_text",
    "normalized_controls",
    "odometry_reset_counter",
    "odometry_time_us",
    "pack_controls",
    "pack_injection_ack",
    "pack_motor_injection",
    "pack_plant_heartbeat",
    "read_injection_ack",
    "read_motor_injection",
    "state_from_odometry",
    "wire_controls",
]

MOTORS = 6
ODOMETRY_ID: int = mavlink.MAVLINK_MSG_ID_ODOMETRY
ODOMETRY_LAYOUT = MessageLayout(mavlink.MAVLink_odometry_message)
CONTROLS_LAYOUT = MessageLayout(mavlink.MAVLink_hil_actuator_controls_message)
HIL_STATE_LAYOUT = MessageLayout(mavlink.MAVLink_hil_state_quaternion_message)
COMMAND_LONG_LAYOUT = MessageLayout(mavlink.MAVLink_command_long_message)
COMMAND_ACK_LAYOUT = MessageLayout(mavlink.MAVLink_command_ack_message)
COMMAND_LONG_ID: int = mavlink.MAVLINK_MSG_ID_COMMAND_LONG
COMMAND_ACK_ID: int = mavlink.MAVLINK_MSG_ID_COMMAND_ACK
INJECT_FAILURE: int = mavlink.MAV_CMD_INJECT_FAILURE
PLANT_COMPONENT_ID: int = mavlink.MAV_COMP_ID_USER1
"""The plant's component id (the world is not an autopilot component)."""
_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_LOCKSTEP = mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
_BODY_FRD = mavlink.MAV_FRAME_BODY_FRD
_ZERO_CONTROLS = (0.0,) * 16
# The answer while flying: time_usec, flags and controls[0..5] change, controls[6..15] and
# mode (ARMED) do not.
_FLYING = HeadPacker(CONTROLS_LAYOUT, 2 + 6, (*_ZERO_CONTROLS[:10], _ARMED))
_F32 = struct.Struct("<f")
# ODOMETRY in wire order: time_usec, x, y, z, q[4], vx, vy, vz, p, q, r, covariances[42],
# frame_id, child_frame_id, reset_counter, estimator_type, quality.
_TIME_USEC = 0
_CHILD_FRAME_ID = 57
_RESET_COUNTER = 58


def odometry_time_us(fields: tuple) -> int:
    """ODOMETRY's ``time_usec`` (plant time, us) from its wire-order fields."""
    return fields[_TIME_USEC]


def odometry_reset_counter(fields: tuple) -> int:
    """ODOMETRY's ``reset_counter`` (a change means a new plant) from its wire-order fields."""
    return fields[_RESET_COUNTER]


def state_from_odometry(fields: tuple) -> VehicleState | None:
    """ODOMETRY in wire order (:data:`ODOMETRY_LAYOUT`) -> VehicleState, or None if a value
    is not finite.

    Velocity is read in ``child_frame_id``: NED as the plant sends it; MAV_FRAME_BODY_FRD
    (what other simulators send) is rotated to NED.
    """
    values = fields[1:14]
    if not all(map(math.isfinite, values)):
        return None
    q = fields[4:8]
    velocity = fields[8:11]
    if fields[_CHILD_FRAME_ID] == _BODY_FRD:
        velocity = _rotate(q, velocity)
    return VehicleState(fields[0] / 1e6, fields[1:4], velocity, q, fields[11:14])


def _rotate(q, v):
    w, x, y, z = q
    cx = 2.0 * (y * v[2] - z * v[1])
    cy = 2.0 * (z * v[0] - x * v[2])
    cz = 2.0 * (x * v[1] - y * v[0])
    return (v[0] + w * cx + y * cz - z * cy, v[1] + w * cy + z * cx - x * cz, v[2] + w * cz + x * cy - y * cx)


def normalized_controls(thrusts_n: Sequence[float], airframe: Airframe) -> list[float]:
    """HIL_ACTUATOR_CONTROLS ``controls[0..5]``: thrust / thrust_max per motor, within the
    plant's range [thrust_min / thrust_max, 1]; NaN becomes 0."""
    k = airframe.thrust_max_n
    lo = airframe.thrust_min_n / k
    out = []
    for t in thrusts_n:
        c = t / k
        out.append(c if lo <= c <= 1.0 else (1.0 if c > 1.0 else lo if c < lo else 0.0))
    return out


def _float32(value: float) -> float:
    return _F32.unpack(_F32.pack(value))[0]


def wire_controls(thrusts_n: Sequence[float], airframe: Airframe) -> list[float]:
    """``controls[0..5]`` exactly as they arrive: :func:`normalized_controls` rounded to
    float32, as MAVLink carries them."""
    return [_float32(c) for c in normalized_controls(thrusts_n, airframe)]


def pack_controls(mav, time_us: int, thrusts_n: Sequence[float], airframe: Airframe,
                  flying: bool) -> bytes:
    """The answer to the state of ``time_us``: HIL_ACTUATOR_CONTROLS with ``controls[0..5]``
    from ``thrusts_n`` (N) and mode ARMED while ``flying``, else all zeros and mode 0.

    ``flags`` bit 0 (lockstep) is always set: the companion answers every state it is
    given, which is all lockstep asks of it; the plant decides the mode. Packed with
    ``mav``'s identity and next sequence number (``mav.seq`` moves on), and signed when
    ``mav`` signs (a plant link with ``--plant-signing-key``).
    """
    signing = mav.signing
    if not signing.sign_outgoing:
        signing = None
    if flying:  # controls[6..15] zero and mode ARMED: packed once (_FLYING)
        data = _FLYING.pack(mav.seq, mav.srcSystem, mav.srcComponent, time_us, _LOCKSTEP,
                            *normalized_controls(thrusts_n, airframe), signing=signing)
    else:
        data = CONTROLS_LAYOUT.pack(mav.seq, mav.srcSystem, mav.srcComponent, time_us, _LOCKSTEP,
                                    *_ZERO_CONTROLS, 0, signing=signing)
    mav.seq = (mav.seq + 1) & 0xFF
    return data


def pack_plant_heartbeat(mav) -> bytes:
    """The companion's HEARTBEAT to the plant (a hexarotor, PX4-like, active), packed with
    ``mav``'s identity and next sequence number."""
    msg = mav.heartbeat_encode(mavlink.MAV_TYPE_HEXAROTOR, mavlink.MAV_AUTOPILOT_PX4,
                               mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0, mavlink.MAV_STATE_ACTIVE)
    data = msg.pack(mav)
    mav.seq = (mav.seq + 1) & 0xFF
    return data


# --- rotor failures -------------------------------------------------------------------------
#
# COMMAND_LONG in wire order: param1..7, command, target_system, target_component,
# confirmation. COMMAND_ACK: command, result, progress, result_param2, target_system,
# target_component.


class MotorInjection(NamedTuple):
    """A rotor failure on the plant link: rotor ``rotor`` (1..6) keeps ``effectiveness``
    (0..1) of its commanded thrust from the state it is sent with on; ``failure_type`` is
    the FAILURE_TYPE the ground station asked for (OK, OFF or SLOW)."""

    rotor: int
    effectiveness: float
    failure_type: int


def pack_motor_injection(mav, injection: MotorInjection, target_system: int = 1, resend: int = 0) -> bytes:
    """The failure injection the companion sends the plant: COMMAND_LONG
    MAV_CMD_INJECT_FAILURE to ``(target_system, PLANT_COMPONENT_ID)``, param1 =
    FAILURE_UNIT_SYSTEM_MOTOR, param2 = the FAILURE_TYPE, param3 = the rotor (1..6, never 0:
    the companion sends one per rotor), param4 = the effectiveness (a fraction 0..1: hexlink's
    use of a parameter MAVLink reserves, so that the plant applies the vehicle's reading of
    the type and need not know it), param5..7 = 0; ``confirmation`` = ``resend`` (0 the first
    time, as MAVLink counts re-sends). Packed with ``mav``'s identity and next sequence
    number, signed when ``mav`` signs, like the controls.
    """
    signing = mav.signing if mav.signing.sign_outgoing else None
    data = COMMAND_LONG_LAYOUT.pack(
        mav.seq, mav.srcSystem, mav.srcComponent, float(MOTOR_UNIT), float(injection.failure_type),
        float(injection.rotor), injection.effectiveness, 0.0, 0.0, 0.0, INJECT_FAILURE, target_system,
        PLANT_COMPONENT_ID, min(resend, 255), signing=signing)
    mav.seq = (mav.seq + 1) & 0xFF
    return data


def read_motor_injection(fields: tuple) -> MotorInjection | str:
    """:func:`pack_motor_injection`'s COMMAND_LONG (wire-order fields, command 420) read
    back, or why the plant cannot apply it (one sentence): a unit other than motors, a type
    other than OK, OFF and SLOW, a rotor other than 1..6, an effectiveness outside 0..1."""
    unit, failure_type, rotor, effectiveness = fields[0], fields[1], fields[2], fields[3]
    if unit != MOTOR_UNIT:
        return f"unit {unit:g} is not a motor (FAILURE_UNIT_SYSTEM_MOTOR, {MOTOR_UNIT})"
    if failure_type not in MOTOR_FAILURE_TYPES:
        return f"failure type {failure_type:g} is not one a rotor takes (OK, OFF or SLOW)"
    if rotor not in range(1, ROTORS + 1):  # a float: 6.5 is no rotor
        return f"there is no rotor {rotor:g} (1-{ROTORS}; the plant takes one rotor at a time)"
    if not 0.0 <= effectiveness <= 1.0:  # NaN too
        return f"effectiveness {effectiveness:g} (param4) is not a fraction from 0 to 1"
    return MotorInjection(int(rotor), effectiveness, int(failure_type))


def pack_injection_ack(mav, result: int, rotor: int, target: tuple[int, int]) -> bytes:
    """The plant's answer to an injection: COMMAND_ACK MAV_CMD_INJECT_FAILURE with ``result``
    (MAV_RESULT), ``result_param2`` = the rotor (0 when the command named none), addressed to
    ``target`` (the sender's system and component); packed and signed as
    :func:`pack_motor_injection`."""
    signing = mav.signing if mav.signing.sign_outgoing else None
    data = COMMAND_ACK_LAYOUT.pack(mav.seq, mav.srcSystem, mav.srcComponent, INJECT_FAILURE, result, 0, rotor,
                                   target[0], target[1], signing=signing)
    mav.seq = (mav.seq + 1) & 0xFF
    return data


def read_injection_ack(fields: tuple) -> tuple[int, int] | None:
    """``(result, rotor)`` of a COMMAND_ACK (wire-order fields) answering an injection; None
    for an ACK of another command."""
    if fields[0] != INJECT_FAILURE:
        return None
    return fields[1], fields[3]


def injection_text(injection: MotorInjection) -> str:
    """``rotor 6 OFF (0 %)``: an injection in words, for notices."""
    name = FAILURE_TYPE_NAMES.get(injection.failure_type, str(injection.failure_type))
    return f"rotor {injection.rotor} {name} ({injection.effectiveness * 100.0:.0f} %)"
