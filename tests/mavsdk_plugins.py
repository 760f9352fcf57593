"""Every MAVSDK plugin call a multicopter script makes, and what the SITL pair answers
(issue 15's table; MAVSDK-Python's examples/ are the guide to which calls those are).

The catalogue is a list of probes (tests/mavsdk_probe.py), on the ground first
(tests/mavsdk_probes_ground.py), then in flight (tests/mavsdk_probes_flight.py), then the
missions, the return and what follows the flight (tests/mavsdk_probes_missions.py), in the
order one session runs them:
tests/test_mavsdk_plugins.py runs each as its own test against one ``hexlink sitl`` and one
MAVSDK System. The module lives with the tests, not in the package: it needs MAVSDK (a
test dependency) and a pair, and what it documents is what CI checks.

    python tests/mavsdk_plugins.py --markdown   # the README's table, from the catalogue
    python tests/mavsdk_plugins.py --record     # run every probe once, print what it answered
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from mavsdk_probe import STATUSES, Probe
from mavsdk_probes_flight import FLIGHT
from mavsdk_probes_ground import GROUND, LISTENED
from mavsdk_probes_missions import MISSIONS

__all__ = ["CATALOGUE", "LISTENED", "TEST", "counts", "markdown", "record"]

CATALOGUE: tuple[Probe, ...] = (*GROUND, *FLIGHT, *MISSIONS)
TEST = "tests/test_mavsdk_plugins.py::test_plugin_call"

_ids = [p.id for p in CATALOGUE]
if len(set(_ids)) != len(_ids):
    raise ValueError(f"two probes share an id: {sorted(i for i in _ids if _ids.count(i) > 1)}")


def counts(probes=CATALOGUE) -> dict[str, int]:
    """How many calls the pair supports, refuses as PX4 does, and does not (or otherwise);
    ``pending`` the probes skipped until their feature lands."""
    tally = Counter(p.status for p in probes if not p.pending)
    return {**{s: tally[s] for s in STATUSES}, "pending": sum(1 for p in probes if p.pending)}


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def markdown(probes=CATALOGUE) -> str:
    """The table: plugin, call, what the pair answers (and does), PX4 SITL's answer where it
    differs, and the pytest id that checks it."""
    rows = ["| plugin | call | the pair answers | PX4 SITL, where different | test id |",
            "|---|---|---|---|---|"]
    for p in probes:
        answered = f"`{p.answer}`" + (f": {p.does}" if p.does else "")
        if p.pending:
            answered = f"(pending: `{p.pending}`) PX4's `{p.answer}` expected: {p.does}"
        px4 = p.px4 or ("the same refusal" if p.refused else "")
        rows.append(f"| {p.plugin} | `{_cell(p.call)}` | {_cell(answered)} | {_cell(px4)} | `{p.id}` |")
    c = counts(probes)
    rows.append("")
    rows.append(f"{len(probes)} calls: {c['supported']} supported as PX4 SITL supports them, "
                f"{c['refused as PX4 does']} refused as PX4 refuses them, {c['unsupported']} unsupported "
                f"or answered otherwise, {c['pending']} pending. Each row is the test "
                f"`{TEST}[<test id>]`.")
    return "\n".join(rows)


def record(probes=CATALOGUE) -> int:
    """Run every probe once against a fresh session; print what each answered and whether
    that is the catalogue's answer. Returns the number of mismatches."""
    from mavsdk_session import open_session

    wrong = 0
    with tempfile.TemporaryDirectory() as folder:
        started = time.monotonic()
        session = open_session(Path(folder), tuple(LISTENED))
        try:
            for p in probes:
                t0 = time.monotonic()
                try:
                    got = session.run(p.run(session), p.timeout_s)
                except Exception as exc:  # noqa: BLE001 - reported, and the next probe runs
                    got = f"raised {type(exc).__name__}: {exc}"
                ok = got == p.answer
                wrong += not ok
                flag = "ok  " if ok else ("PEND" if p.pending else "FAIL")
                print(f"{flag} {p.id:55s} {time.monotonic() - t0:5.1f} s  {got}", flush=True)
        finally:
            session.close()
        print(f"{len(probes)} probes, {wrong} not as catalogued, {time.monotonic() - started:.1f} s of wall time")
    return wrong


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--markdown", action="store_true", help="print the table (README, MAVSDK)")
    what.add_argument("--record", action="store_true", help="run every probe against a fresh pair")
    args = parser.parse_args(argv)
    if args.markdown:
        print(markdown())
        return 0
    return 1 if record() else 0


if __name__ == "__main__":
    sys.exit(main())
