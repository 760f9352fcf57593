"""MAVLink 2 message signing: the key file, pymavlink's signing state, and what to trust.

``--signing-key FILE`` names a file that holds a passphrase; the 32-byte key is the
SHA-256 of its UTF-8 bytes, as MAVProxy's ``signing setup PASSPHRASE`` makes it, so both
ends can be set up from the same words. Whitespace around the passphrase (the newline an
editor adds) is not part of it.

How a link sets signing up (hexlink.link, hexlink.gcs_client), with :func:`setup_signing`
on the pymavlink ``MAVLink`` object it packs and parses with:

- ``signing.secret_key`` = the key: every parsed message's signature is checked, and only
  a message that carries a valid, fresh signature comes out with ``msg._signed`` True.
- ``signing.sign_outgoing`` = True: everything the link sends is signed.
- ``signing.timestamp`` = now, in MAVLink's units (10 us since 2015-01-01 UTC, from the
  wall clock even in lockstep SITL: the timestamp guards against replay between real
  clocks), and ``signing.link_id`` = the link's number.
- ``signing.allow_unsigned_callback`` accepting everything: unsigned and wrongly signed
  messages are then parsed instead of raising ``MAVError("Invalid signature")``, and the
  vehicle decides (it answers harmless requests and refuses, drops and counts the rest).

:func:`is_trusted` then reads the verdict off a parsed message, and :func:`is_harmless`
says which messages may be served without it. Parse with :class:`SigningMAVLink` (or
:func:`new_mavlink`; for another dialect mix :class:`SignatureFirst` into its ``MAVLink``)
rather than pymavlink's plain ``MAVLink``: pymavlink records a stream's timestamp before
checking the signature, so one forged packet with a far-future timestamp would lock the
real sender out; the mixin checks the signature first.
"""

from __future__ import annotations

import hashlib
import hmac
import os
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from hexlink.errors import HexlinkError

__all__ = [
    "SIGNING_EPOCH_UNIX_S",
    "SignatureFirst",
    "SigningKeyError",
    "SigningMAVLink",
    "is_harmless",
    "is_trusted",
    "key_from_passphrase",
    "load_signing_key",
    "new_mavlink",
    "setup_signing",
    "signing_timestamp",
]

SIGNING_EPOCH_UNIX_S = 1420070400  # 2015-01-01 00:00:00 UTC, MAVLink's signing epoch
_TICKS_PER_S = 100_000  # signing timestamps count 10 us

# Messages that change nothing, so that an unsigned copy may still be answered: reading
# the parameters and the mission, and HEARTBEAT (which the vehicle only counts for link
# loss detection when it is signed). Telemetry is broadcast anyway; what must not happen
# is that a stranger commands, uploads or tunes the vehicle.
_HARMLESS_TYPES = frozenset({
    "HEARTBEAT",
    "PARAM_REQUEST_LIST",
    "PARAM_REQUEST_READ",
    "MISSION_REQUEST_LIST",
    "MISSION_REQUEST_INT",
    "MISSION_REQUEST",
})
# Commands that only ask for a message.
_HARMLESS_COMMANDS = frozenset({
    mavlink2.MAV_CMD_REQUEST_MESSAGE,
    mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL,
    mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
    mavlink2.MAV_CMD_GET_HOME_POSITION,
})


class SigningKeyError(HexlinkError):
    """A signing key file that cannot be used; the message is one sentence."""


def key_from_passphrase(passphrase: str) -> bytes:
    """The 32-byte signing key of a passphrase: SHA-256 of its UTF-8 bytes (MAVProxy's)."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def load_signing_key(path: str | os.PathLike[str]) -> bytes:
    """Read a passphrase file and return its key; :class:`SigningKeyError` if unusable."""
    name = os.fspath(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise SigningKeyError(
            f"cannot read signing key file {name} ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise SigningKeyError(f"signing key file {name} is not UTF-8 text") from None
    passphrase = text.strip()
    if not passphrase:
        raise SigningKeyError(f"signing key file {name} holds no passphrase")
    return key_from_passphrase(passphrase)


def signing_timestamp(unix_time_s: float) -> int:
    """A MAVLink signing timestamp (10 us ticks since 2015-01-01 UTC) for a Unix time."""
    return max(0, int((unix_time_s - SIGNING_EPOCH_UNIX_S) * _TICKS_PER_S))


def _accept_all(mav: Any, msg_id: int) -> bool:
    return True


def setup_signing(
    mav: mavlink2.MAVLink,
    key: bytes,
    *,
    unix_time_s: float,
    link_id: int = 0,
    sign_outgoing: bool = True,
    accept_unsigned: bool = True,
) -> None:
    """Set pymavlink's signing state on ``mav`` (see the module docstring).

    Parameters
    ----------
    mav : pymavlink MAVLink
        The object the link packs and parses with.
    key : bytes
        32 bytes, from :func:`load_signing_key`.
    unix_time_s : float
        Wall-clock time (``time.time()``), for the outgoing timestamp.
    link_id : int
        0..255, the link's number in outgoing signatures.
    sign_outgoing : bool
        Sign everything sent.
    accept_unsigned : bool
        Hand unsigned and badly signed messages on (with ``_signed`` False) instead of
        raising; the vehicle needs them to answer harmless requests and count refusals.
    """
    if len(key) != 32:
        raise ValueError(f"a MAVLink signing key has 32 bytes, not {len(key)}")
    mav.signing.secret_key = bytes(key)
    mav.signing.link_id = link_id & 0xFF
    mav.signing.timestamp = max(mav.signing.timestamp, signing_timestamp(unix_time_s))
    mav.signing.sign_outgoing = sign_outgoing
    mav.signing.allow_unsigned_callback = _accept_all if accept_unsigned else None


def is_trusted(msg: Any) -> bool:
    """True when ``msg`` came with a valid, fresh signature under the configured key.

    pymavlink sets ``msg._signed`` only after checking the signature against
    ``signing.secret_key`` and the stream's timestamp, so it is False for unsigned,
    wrongly signed and replayed messages, and for every message parsed without a key.
    """
    return bool(getattr(msg, "_signed", False))


def is_harmless(msg: Any) -> bool:
    """True for messages that change nothing: reads of parameters and the mission (and a
    download's closing ACCEPTED ACK), and commands that only request a message. Everything
    else needs :func:`is_trusted` when signing is required."""
    kind = msg.get_type()
    if kind in _HARMLESS_TYPES:
        return True
    if kind == "MISSION_ACK":
        # A download's closing ACK; only an error ACK can cancel an upload.
        return msg.type == mavlink2.MAV_MISSION_ACCEPTED
    if kind in ("COMMAND_LONG", "COMMAND_INT"):
        return msg.command in _HARMLESS_COMMANDS
    return False


class SignatureFirst:
    """Mixin for any pymavlink dialect's ``MAVLink``: the signature is checked before the
    stream's timestamp moves.

    pymavlink 2.4.50 stores a stream's timestamp first and compares signatures after, so
    a forged packet (any signature) with a timestamp far ahead would make every genuine
    packet of that stream look old. With this mixin an invalid signature changes nothing:
    ``class LinkMAVLink(SignatureFirst, ardupilotmega.MAVLink): pass``.
    """

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        secret = self.signing.secret_key  # type: ignore[attr-defined]
        if secret is None:
            return False
        expected = hashlib.sha256(secret + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(expected, bytes(msgbuf[-6:])):
            return False
        return super().check_signature(msgbuf, srcSystem, srcComponent)  # type: ignore[misc]


class SigningMAVLink(SignatureFirst, mavlink2.MAVLink):
    """pymavlink's common-dialect ``MAVLink`` with :class:`SignatureFirst`."""


def new_mavlink(
    system_id: int,
    component_id: int,
    key: bytes | None = None,
    *,
    unix_time_s: float = 0.0,
    link_id: int = 0,
) -> SigningMAVLink:
    """A pymavlink packer/parser with our ids, signing set up when ``key`` is given."""
    mav = SigningMAVLink(None, srcSystem=system_id, srcComponent=component_id)
    if key is not None:
        setup_signing(mav, key, unix_time_s=unix_time_s, link_id=link_id)
    return mav
