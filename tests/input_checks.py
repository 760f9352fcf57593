"""Test-only helpers for the input property tests: run a command in-process under a
deadline and read its one-sentence refusal.

:func:`refusal` runs ``sim.cli.main`` or ``hexlink.cli.main`` with stderr captured and a
wall-clock deadline (SIGALRM: a hang fails the test instead of wedging it), and returns the
``PROG: error: ...`` line after checking the rules every user error follows: exit status 2,
no traceback, one line (argparse's own refusals put their usage line first).
"""

from __future__ import annotations

import contextlib
import io
import signal
from collections.abc import Callable, Iterator, Sequence

__all__ = ["Hung", "deadline", "is_one_sentence", "outcome", "refusal"]


class Hung(Exception):
    """The code under test did not return before its deadline."""


@contextlib.contextmanager
def deadline(seconds: float, what: str) -> Iterator[None]:
    """Raise :class:`Hung` in the block once ``seconds`` of wall time have passed."""

    def expire(signum, frame):
        raise Hung(f"{what} did not return within {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


def outcome(main: Callable[[Sequence[str]], int], argv: Sequence[str],
            seconds: float = 20.0) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of ``main(argv)`` run here, within ``seconds``."""
    out, err = io.StringIO(), io.StringIO()
    with deadline(seconds, " ".join(argv)), contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(err):
        try:
            status = main(list(argv))
        except SystemExit as exc:  # argparse
            status = exc.code if isinstance(exc.code, int) else 2
    return status, out.getvalue(), err.getvalue()


def is_one_sentence(text: str) -> bool:
    """One line, no traceback, not empty, not a novel."""
    return (bool(text.strip()) and "\n" not in text.strip() and "Traceback" not in text
            and len(text) < 400)


def refusal(main: Callable[[Sequence[str]], int], prog: str, argv: Sequence[str],
            seconds: float = 20.0) -> str:
    """The error line ``main(argv)`` ends with: exit 2, ``PROG...: error: ...``, one line
    (after argparse's usage line, if it refused the value itself), no traceback."""
    status, _, err = outcome(main, argv, seconds)
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("\r")]
    assert status == 2, (status, err)
    assert "Traceback" not in err, err
    assert lines, "nothing on stderr"
    if lines[0].startswith("usage:"):  # argparse: usage, then "prog command: error: ..."
        lines = [line for line in lines[1:] if not line.startswith(" ")]
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith(prog) and ": error: " in line, line
    assert is_one_sentence(line), line
    return line
