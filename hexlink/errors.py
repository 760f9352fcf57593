"""The library's one error root: every mistake a user can make ends as one sentence.

Every domain error (a mission that cannot be flown, an airframe file that does not load,
a bad wind option, an unreadable log, an unusable signing key, a port in use) derives from
:class:`HexlinkError`, so the command line catches exactly one type, prints its message as
``PROG: error: MESSAGE`` and exits with status 2, and a library user can catch everything
hexlink raises on purpose with one ``except``. Errors that mean a bug in hexlink are not
``HexlinkError`` and keep their traceback.

This module imports nothing of hexlink's, so any module of either package may import it.
"""

from __future__ import annotations

__all__ = ["HexlinkError", "UserError"]


class HexlinkError(Exception):
    """Something the user caused and can fix; the message is one sentence naming it."""


class UserError(HexlinkError):
    """A bad command-line value or a command that cannot run as asked (one sentence)."""
