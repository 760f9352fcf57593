"""Reproduce README's seed 000 table: ``python -m sim.paper_table``.

Flies the paper's five test missions with both planar controllers (test 5 with the
paper's noise, ten seeds, as the paper does) and prints a Markdown table of the offsets
beside the paper's own figures. The paper's rotors are ideal (thrust as commanded), so the
table flies with rotor time constant 0, not the airframe's default lag (sim/rotors.py).
Each row is what ``hexsim run MISSION --controller C [--noise SEED] --motor-tau 0 --json``
reports.
"""

from __future__ import annotations

import sys

from hexlink.airframe import PlanarHexParams
from hexlink.mission.files import load_mission
from hexlink.navigation import flown_mission
from hexlink.params import Params
from sim.bundled_missions import missions_dir
from sim.closed_loop import RunConfig, fly_planar
from sim.rotors import ideal_rotors

# Section 4 of seed 000: (mean, std, max) trajectory offset in metres. Test 2's mean above
# its max and test 5's std range are the paper's own (docs/errata.md, seed 000 erratum 15).
PAPER = {
    1: (0.2, 0.42, 1.13),
    2: (0.9, 0.022, 0.42),
    3: (0.62, 0.032, 1.21),
    4: (0.62, 0.29, 1.43),
    5: (0.58, 0.26, 1.31),
}


def _fly(test: int, controller: str) -> tuple[float, float, float, float]:
    waypoints = flown_mission(load_mission(missions_dir() / f"seed000_test{test}.plan"),
                              Params(airframe_kind="planar-hex").nav_settings(), attitude_items=False)
    seeds = range(10) if test == 5 else [None]
    model = ideal_rotors(PlanarHexParams())  # the paper's rotors: no lag
    runs = [fly_planar(waypoints, controller, model, RunConfig(noise_seed=s)) for s in seeds]
    n = len(runs)
    return (
        sum(r.offset.mean for r in runs) / n,
        sum(r.offset.std for r in runs) / n,
        max(r.offset.max for r in runs),
        sum(r.flight_time_s for r in runs) / n,
    )


def main() -> int:
    header = ("| test | paper mean / std / max (m) | lelkov mean / std / max (m) "
              "| path mean / std / max (m) | flight time lelkov / path (s) |")
    rows = [header, "|---|---|---|---|---|"]
    for test, (pm, ps, px) in PAPER.items():
        print(f"flying test {test} ...", file=sys.stderr)
        lm, ls, lx, lt = _fly(test, "lelkov")
        qm, qs, qx, qt = _fly(test, "path")
        label = f"{test} (10 noise seeds)" if test == 5 else str(test)
        rows.append(f"| {label} | {pm:.2f} / {ps:.3f} / {px:.2f} | {lm:.2f} / {ls:.2f} / {lx:.2f} "
                    f"| {qm:.3f} / {qs:.3f} / {qx:.3f} | {lt:.1f} / {qt:.1f} |")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
