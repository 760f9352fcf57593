"""``hexsim tune``: the objective, the bounds, and a tiny optimisation that keeps or improves
its objective and writes a gains file that ``hexsim run --gains`` flies."""

from __future__ import annotations

import math

import pytest
from sweep_helpers import hop_mission

from hexlink.errors import UserError
from hexlink.gains_file import load_gains
from sim import run_options
from sim.cli import main
from sim.sweep_pool import LocalPool
from sim.sweep_spec import spec_from
from sim.tune import FAILED_COST, Objective, Tuner, default_bounds, parse_bound, split_ties


@pytest.fixture(scope="module")
def hop(tmp_path_factory):
    return hop_mission(tmp_path_factory.mktemp("missions"))


def flight(outcome="completed", mean=0.1, p95=0.3, top=0.5, time_s=4.0, saturation=0.0):
    return {"outcome": outcome, "offset_mean_m": mean, "offset_p95_m": p95, "offset_max_m": top,
            "flight_time_s": time_s, "saturation_fraction": saturation}


def test_the_objective_adds_time_and_saturation_and_fails_a_failed_flight():
    assert Objective("max").cost([flight(top=0.5), flight(top=0.7)]) == 0.7
    assert Objective("mean").cost([flight(mean=0.1), flight(mean=0.3)]) == pytest.approx(0.2)
    assert Objective("p95", time_weight=0.01, saturation_penalty=2.0).flight_cost(
        flight(p95=0.3, time_s=10.0, saturation=0.25)) == pytest.approx(0.3 + 0.1 + 0.5)
    assert Objective("max").cost([flight(), flight(outcome="diverged")]) == FAILED_COST
    assert Objective("max").flight_cost(flight(top=None)) == FAILED_COST
    assert math.isfinite(FAILED_COST)
    with pytest.raises(UserError, match="max, p95, mean"):
        Objective("median")
    with pytest.raises(UserError, match="--time-weight"):
        Objective("max", time_weight=-1.0)


def test_a_relative_objective_is_decided_by_the_flight_that_gains_least():
    relative = Objective("max", relative=True)
    start = [flight(top=1.0), flight(top=0.1)]
    assert relative.cost(start) == 1.0  # the starting gains against themselves
    reference = [relative.flight_cost(f) for f in start]
    # Plain max prefers this candidate (0.5 < 1.0) though its second flight got twice worse.
    candidate = [flight(top=0.5), flight(top=0.2)]
    assert Objective("max").cost(candidate) == 0.5
    assert relative.cost(candidate, reference) == pytest.approx(2.0)
    assert relative.cost([flight(top=0.5), flight(top=0.05)], reference) == pytest.approx(0.5)
    assert relative.cost([flight(), flight(outcome="stuck")], reference) == FAILED_COST
    assert Objective("mean", relative=True).cost([flight(mean=0.1), flight(mean=0.3)], [0.2, 0.3]) == \
        pytest.approx(0.75)
    assert "each flight's over its own with the starting gains" in relative.describe()


def test_a_tied_gain_flies_the_value_of_the_gain_it_is_tied_to():
    params = dict(parse_bound(text, "planar-hex") for text in ("LOC_K2=1..5", "LOC_K4=LOC_K2", "LOC_K6=2..6"))
    assert params == {"LOC_K2": (1.0, 5.0), "LOC_K4": "LOC_K2", "LOC_K6": (2.0, 6.0)}
    bounds, ties = split_ties(params, "planar-hex")
    assert bounds == {"LOC_K2": (1.0, 5.0), "LOC_K6": (2.0, 6.0)} and ties == {"LOC_K4": "LOC_K2"}
    tuner = Tuner([], [], list(bounds), list(bounds.values()), Objective(), None, start={"LOC_K2": 2.4, "LOC_K6": 4.65},
                  ties=ties)
    assert tuner.gains_of([3.0, 4.0]) == {"LOC_K2": 3.0, "LOC_K6": 4.0, "LOC_K4": 3.0}
    for texts, words in ((("LOC_K4=LOC_K2",), "not tuned"), (("LOC_K2=1..20", "LOC_N2=LOC_K2"), "range is 0 to 10")):
        with pytest.raises(UserError, match=words) as caught:
            split_ties(dict(parse_bound(t, "planar-hex") for t in texts), "planar-hex")
        assert "\n" not in str(caught.value)


def test_bounds_default_to_a_quarter_to_four_times_inside_the_range():
    assert default_bounds("LEL_KPX") == (0.45 / 4, 0.45 * 4)
    assert default_bounds("LEL_FLOOR") == (0.05 / 4, 0.2)
    assert parse_bound("LEL_KPZ=0.5..2", "planar-hex") == ("LEL_KPZ", (0.5, 2.0))
    for text, words in (("LEL_KPZ=2..0.5", "LO below HI"), ("LEL_KPZ=0..99", "range is 0 to 20"),
                        ("NAV_ACC_RAD=1..2", "not a gain"), ("LYA_K1_ATT=1..2", "omni-hex"),
                        ("NOPE=1..2", "no parameter")):
        with pytest.raises(UserError, match=words):
            parse_bound(text, "planar-hex")


def test_a_tiny_tuning_keeps_or_improves_its_objective_and_writes_a_loadable_gains_file(tmp_path, hop):
    out = tmp_path / "gains.toml"
    cells = spec_from(None, [f"mission={hop}"]).cells()
    lines = []
    with LocalPool(1) as pool:
        tuner = Tuner(cells, ["--controller=lelkov"], ["LEL_KPZ"], [(0.3, 3.0)], Objective("max"), pool,
                      start={"LEL_KPZ": 1.3}, out=str(out), say=lines.append)
        result = tuner.run(maxiter=2, popsize=2, seed=0)
    assert result.cost <= result.start_cost
    assert result.flights == 1 + 5 + 2 * 5  # the start, the population, two generations
    assert [line.startswith("generation ") for line in lines] == [False, True, True]
    assert result.history == sorted(result.history, reverse=True)
    gains = load_gains(out, "planar-hex")
    assert gains == result.gains and 0.3 <= gains["LEL_KPZ"] <= 3.0
    # The file flies what the tuner measured, to the bit.
    flown, _ = run_options.fly(run_options.parse_argv([hop, "--controller=lelkov", f"--gains={out}"]))
    assert flown.offset.max == result.cost


def test_the_command_writes_gains_and_refuses_bad_input_in_one_sentence(capsys, tmp_path, hop):
    out = tmp_path / "gains.toml"
    code = main(["tune", "--controller", "path", "--axis", f"mission={hop}", "--param", "PATH_KP=0.4..1.6",
                 "--popsize", "1", "--maxiter", "1", "-j", "1", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "starting gains" in captured.err and "generation 1" in captured.err
    assert list(load_gains(out, "planar-hex")) == ["PATH_KP"]
    assert captured.out.startswith("PATH_KP = ")
    # The file says the command that made it.
    assert out.read_text().splitlines()[0] == (f"# hexsim tune --controller path --axis mission={hop} --param "
                                               f"PATH_KP=0.4..1.6 --popsize 1 --maxiter 1 -j 1 --out {out}")
    tied = tmp_path / "tied.toml"
    code = main(["tune", "--controller", "lelkov", "--axis", f"mission={hop}", "--param", "LOC_K2=2..3",
                 "--param", "LOC_K4=LOC_K2", "--relative", "--popsize", "1", "--maxiter", "1", "-j", "1",
                 "--out", str(tied)])
    assert code == 0, capsys.readouterr().err
    gains = load_gains(tied, "planar-hex")
    assert set(gains) == {"LOC_K2", "LOC_K4"} and gains["LOC_K2"] == gains["LOC_K4"]
    assert "best: " in capsys.readouterr().err
    for argv, words in (
        (["--controller", "lyapunov"], "flies the omni-hex airframe"),
        (["--param", "LEL_KPZ=1..99"], "range is 0 to 20"),
        (["--axis", "controller=path"], "not swept here"),
        (["--objective", "median"], "--objective"),
        (["--controller", "path", "--axis", "noise_seed=x"], "whole numbers"),
    ):
        code = main(["tune", "--axis", f"mission={hop}", *argv, "--out", str(tmp_path / "x.toml")])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and err[-1].startswith("hexsim: error: ") and words in err[-1], (argv, err)
