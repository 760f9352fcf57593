"""``hexsim sweep``: the specification, the rows, resuming, seeds, re-flying a row, runs that
fail, Ctrl-C, and the Dask pool (skipped without distributed)."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import shlex
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from sitl_helpers import hexsim_command, wait_until
from sweep_helpers import DieOnceThenFly, die_on_lelkov, hop_mission, imports_before_flying

from sim import run_options, sweep_rows
from sim.cli import main
from sim.sweep import run_sweep
from sim.sweep_pool import FIGURES, LocalPool, RunTask, fly_task
from sim.sweep_spec import Cell, SweepSpecError, derive_seed, load_spec_file, spec_from

TESTS = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def hop(tmp_path_factory):
    return hop_mission(tmp_path_factory.mktemp("missions"))


def grid(hop, *more):
    return spec_from(None, [f"mission={hop}", "controller=path,lelkov", "noise_seed=0..1", *more])


def sweep(spec, out, jobs=1, **kw):
    with LocalPool(jobs) as pool:
        return run_sweep(spec, str(out), pool, progress=False, **kw)


# --- the specification --------------------------------------------------------------------


def test_values_ranges_vectors_failures_and_globs(tmp_path):
    for name in ("a.plan", "b.plan"):
        (tmp_path / name).write_text("")
    spec = spec_from(None, [f"mission={tmp_path}/*.plan", "noise_seed=2..4", "mass_scale=0.8..1.2:3",
                            "wind=0,0,0/0,5.0,-1", "motor_fail=3@12+4@13.5:0.5,none", "motor_tau=default,0"])
    axes = dict(spec.axes)
    assert axes["mission"] == (f"{tmp_path}/a.plan", f"{tmp_path}/b.plan")
    assert axes["noise_seed"] == ("2", "3", "4")
    assert axes["mass_scale"] == ("0.8", "1", "1.2")
    assert axes["wind"] == ("0,0,0", "0,5,-1")
    assert axes["motor_fail"] == ("3@12:0+4@13.5:0.5", "none")
    assert spec.grid_size == 2 * 3 * 3 * 2 * 2 * 2 == len(spec.cells())
    cell = Cell((("mission", "m.plan"), ("wind", "0,5,-1"), ("mass_scale", "1.2"),
                 ("motor_fail", "3@12:0+4@13.5:0.5"), ("motor_tau", "0")))
    assert cell.argv() == ["m.plan", "--wind=0,5,-1", "--plant-mass-scale=1.2", "--motor-fail=3@12:0",
                           "--motor-fail=4@13.5:0.5", "--motor-tau=0"]


def test_a_file_gives_the_axes_and_the_command_line_replaces_them(tmp_path, hop):
    path = tmp_path / "sweep.toml"
    path.write_text(f'[sweep]\nseed = 7\nsample = 3\n[axes]\nmission = "{hop}"\ncontroller = ["path", "lelkov"]\n'
                    'noise_seed = "0..3"\nwind = ["0,0,0", "0,5,0"]\nmass_scale = [0.9, 1.1]\n')
    spec = spec_from(load_spec_file(str(path)), ["controller=path"])
    assert spec.seed == 7 and spec.sample == 3
    assert dict(spec.axes)["controller"] == ("path",)
    assert dict(spec.axes)["mass_scale"] == ("0.9", "1.1")
    cells = spec.cells()
    assert len(cells) == 3 and [c.key for c in cells] == [c.key for c in spec.cells()]  # the same draw
    other = spec_from(load_spec_file(str(path)), ["controller=path"], seed=8).cells()
    assert [c.key for c in other] != [c.key for c in cells]  # 3 of 16: another seed, another draw


def test_derived_seeds_are_stable_and_shared_by_controllers(hop):
    # Locked: the same sweep seed and cell fly the same noise on every machine and version.
    assert derive_seed(0, "noise", "mission=hop.waypoints;noise_seed=0") == 2793463552
    assert derive_seed(7, "turbulence", "mission=hop.waypoints;turbulence=light") == 3002081279
    cells = grid(hop, "turbulence=none,light").cells()
    by = {c.key: c.seeds() for c in cells}
    for cell in cells:
        twin = cell.key.replace("controller=path", "controller=lelkov")
        assert by[twin] == by[cell.key]  # common random numbers: the controller is not seeded
    noise = {c.value_map()["noise_seed"]: c.seeds()["noise"] for c in cells}
    assert noise["0"] != noise["1"]
    assert {c.seeds()["turbulence"] is None for c in cells if "turbulence=none" in c.key} == {True}
    reseeded = spec_from(None, [f"mission={hop}", "noise_seed=0"], seed=1).cells()[0].seeds()["noise"]
    assert reseeded != spec_from(None, [f"mission={hop}", "noise_seed=0"]).cells()[0].seeds()["noise"]
    literal = spec_from(None, [f"mission={hop}", "noise_seed=4", "turbulence=light", "turbulence_seed=2"],
                        literal_seeds=True).cells()[0]
    assert literal.seeds() == {"noise": 4, "turbulence": 2, "sensors": None}  # sensors: estimate mode only
    assert literal.argv()[-2:] == ["--noise=4", "--turbulence-seed=2"]


def test_a_condition_sets_its_axes_and_labels_its_draws_by_the_replicate(hop):
    spec = spec_from(None, [f"mission={hop}", "controller=path,lelkov",
                            "condition=nominal,noise,wind_turbulence,mass_inertia,rotor_lag,estimate",
                            "replicate=0..1"])
    cells = {(c.value_map()["controller"], c.value_map()["condition"], c.value_map()["replicate"]): c
             for c in spec.cells()}
    assert len(cells) == 24
    assert cells["path", "nominal", "0"].argv() == [hop, "--controller=path"]
    assert cells["path", "mass_inertia", "1"].argv() == [hop, "--controller=path", "--plant-mass-scale=1.1",
                                                         "--plant-inertia-scale=1.2"]
    assert cells["path", "rotor_lag", "0"].argv()[2:] == ["--motor-tau=0.1"]
    noise = [cells["path", "noise", r].seeds()["noise"] for r in "01"]
    assert None not in noise and noise[0] != noise[1]  # a draw per replicate
    windy = cells["lelkov", "wind_turbulence", "1"]
    assert windy.argv()[2:4] == ["--wind=0,5,0", "--turbulence=moderate"]
    assert windy.seeds()["turbulence"] == cells["path", "wind_turbulence", "1"].seeds()["turbulence"]  # shared
    assert cells["path", "estimate", "0"].argv()[2] == "--state=estimate"
    assert cells["path", "estimate", "0"].seeds()["sensors"] is not None
    assert cells["path", "nominal", "1"].seeds() == {"noise": None, "turbulence": None, "sensors": None}
    literal = spec_from(None, [f"mission={hop}", "condition=noise", "replicate=4"], literal_seeds=True).cells()[0]
    assert literal.argv()[-1] == "--noise=4"
    with pytest.raises(SweepSpecError, match="the condition axis sets wind itself") as caught:
        spec_from(None, [f"mission={hop}", "condition=nominal,wind_turbulence", "wind=0,2,0"])
    assert "\n" not in str(caught.value)
    with pytest.raises(SweepSpecError, match="axis condition takes nominal, noise"):
        spec_from(None, [f"mission={hop}", "condition=gale"])


def test_cells_with_the_same_command_line_share_one_run(tmp_path, hop):
    out = tmp_path / "rows.csv"
    report = sweep(spec_from(None, [f"mission={hop}", "condition=nominal,noise", "replicate=0..2"]), out)
    # nominal draws nothing: its three replicates are one command line, flown once.
    assert (report.flown, report.rows, report.outcomes) == (4, 6, {"completed": 6})
    rows = sweep_rows.read_rows(out)
    nominal = [r for r in rows if r["condition"] == "nominal"]
    assert len(nominal) == 3 and len({r["key"] for r in nominal}) == 3
    assert len({(r["command"], r["offset_max_m"], r["wall_s"]) for r in nominal}) == 1
    noisy = [r for r in rows if r["condition"] == "noise"]
    assert len({r["command"] for r in noisy}) == 3 and len({r["offset_max_m"] for r in noisy}) == 3
    assert "4 runs flown for 6 rows" in report.line()


@pytest.mark.parametrize(("axes", "words"), [
    (["mission=m.plan", "controler=path"], "unknown sweep axis 'controler'"),
    (["controller=path"], "needs the mission axis"),
    (["mission=m.plan", "wind=0,5"], "N,E,D triples"),
    (["mission=m.plan", "noise_seed=5..2"], "must run upwards"),
    (["mission=m.plan", "mass_scale=0.9..1.1"], "LO..HI:N"),
    (["mission=m.plan", "turbulence=gale"], "none, light, moderate or severe"),
    (["mission=m.plan", "motor_fail=9@1"], "motor-fail"),
    (["mission=m.plan", "controller=path,path"], "twice"),
    (["mission=m.plan", "controller=path", "controller=lelkov"], "given twice"),
    (["mission=nothing-here-*.plan"], "matches no file"),
    (["mission"], "NAME=VALUES"),
])
def test_a_bad_specification_is_one_sentence(axes, words):
    with pytest.raises(SweepSpecError) as caught:
        spec_from(None, axes)
    assert words in str(caught.value) and "\n" not in str(caught.value)


@pytest.mark.parametrize(("argv", "words"), [
    (["--axis", "controller=path,lyapunov"], "flies the omni-hex airframe"),
    (["--axis", "noise_seed=x"], "whole numbers"),
    (["--axis", "bogus=1"], "unknown sweep axis"),
    (["--axis", "mass_scale=50"], "outside 0.1..10"),
    (["--axis", "gains=/no/such/gains.toml"], "cannot read gains file"),
])
def test_the_command_refuses_a_bad_cell_in_one_sentence_exit_2(capsys, tmp_path, hop, argv, words):
    out = tmp_path / "rows.csv"
    code = main(["sweep", "--axis", f"mission={hop}", *argv, "--out", str(out), "-j", "1", "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert err[-1].startswith("hexsim: error: ") and words in err[-1]
    assert not out.exists()  # refused before anything is written


# --- rows, resuming, re-flying --------------------------------------------------------------


def test_a_small_grid_gives_its_rows_and_summary(tmp_path, hop):
    out = tmp_path / "rows.csv"
    report = sweep(grid(hop), out)
    assert report.flown == 4 and report.outcomes == {"completed": 4}
    rows = sweep_rows.read_rows(out)
    assert [(r["controller"], r["noise_seed"]) for r in rows] == [
        ("path", "0"), ("path", "1"), ("lelkov", "0"), ("lelkov", "1")]
    assert list(rows[0]) == ["key", "mission", "controller", "noise_seed", "sweep_seed", "seed_noise",
                             "seed_turbulence", "seed_sensors", *FIGURES, "command"]
    for row in rows:
        assert row["outcome"] == "completed" and row["error"] == "" and row["seed_turbulence"] == ""
        p50, p95, top = (float(row[f"offset_{k}_m"]) for k in ("p50", "p95", "max"))
        assert 0.0 < p50 <= p95 <= top
        assert 0.0 <= float(row["saturation_fraction"]) <= 1.0
        assert row["command"] == (f"hexsim run {shlex.quote(hop)} --controller={row['controller']} "
                                  f"--noise={row['seed_noise']}")
    assert rows[0]["seed_noise"] == rows[2]["seed_noise"] != rows[1]["seed_noise"]
    # The controllers differ, so the runs do.
    assert rows[0]["offset_max_m"] != rows[2]["offset_max_m"]


def test_a_rerun_flies_nothing_and_a_cut_row_is_flown_again(tmp_path, hop):
    out = tmp_path / "rows.csv"
    sweep(grid(hop), out)
    before = out.read_bytes()
    first = sweep_rows.read_rows(out)
    again = sweep(grid(hop), out)
    assert again.flown == 0 and again.resumed == 4 and out.read_bytes() == before
    out.write_bytes(before[:-20])  # the last row cut mid-line, as a crash mid-write leaves it
    third = sweep(grid(hop), out)
    assert third.flown == 1
    rows = sweep_rows.read_rows(out)
    assert len({r["key"] for r in rows}) == len(rows) == 4
    # The row flown again is the row that was cut: the same figures, but for its wall time.
    for old, new in zip(first, rows):
        assert {k: v for k, v in old.items() if k != "wall_s"} == {k: v for k, v in new.items() if k != "wall_s"}


def test_a_recorded_command_flies_its_row_again_to_the_bit(tmp_path, hop):
    out = tmp_path / "rows.csv"
    sweep(spec_from(None, [f"mission={hop}", "controller=lelkov", "noise_seed=3", "wind=0,2,0",
                           "turbulence=light", "mass_scale=1.1"]), out)
    row = sweep_rows.read_rows(out)[0]
    argv = shlex.split(row["command"])
    assert argv[:2] == ["hexsim", "run"]
    again = fly_task(RunTask("again", tuple(argv[2:])))
    for name in FIGURES:
        if name in ("wall_s", "reason", "outcome", "error"):
            continue
        if again[name] is None:  # a figure this run has not (the estimate's, on the truth)
            assert row[name] == "", name
            continue
        assert float(row[name]) == again[name], name  # repr(float) in the CSV reads back exactly
    result, _ = run_options.fly(run_options.parse_argv(argv[2:]))
    assert result.offset.max == float(row["offset_max_m"])
    # The command line itself, in a shell: the same figures as hexsim run --json rounds them.
    # Its exit status says whether the run completed (1: it did not), and that depends on
    # the drawn seeds, which depend on the mission's path, a temporary one: either will do.
    shown = subprocess.run(hexsim_command(*argv[1:], "--json"), capture_output=True, text=True, timeout=120,
                           check=False)
    assert shown.returncode == (0 if row["outcome"] == "completed" else 1), shown.stderr
    summary = json.loads(shown.stdout.strip().splitlines()[-1])
    assert summary["offset_m"]["max"] == round(float(row["offset_max_m"]), 5)


def test_another_sweeps_file_is_refused(tmp_path, hop):
    out = tmp_path / "rows.csv"
    sweep(spec_from(None, [f"mission={hop}", "controller=path"]), out)
    with pytest.raises(Exception, match="another sweep"):
        sweep(grid(hop), out)
    with pytest.raises(Exception, match="sweep seed 0, not 5"):
        sweep(spec_from(None, [f"mission={hop}", "controller=path"], seed=5), out)


# --- runs that fail -----------------------------------------------------------------------------


def test_a_run_that_raises_or_runs_too_long_is_a_row(tmp_path, hop, monkeypatch):
    real_fly = run_options.PreparedRun.fly

    def fly(self, progress=None):
        if self.controller == "lelkov":
            raise RuntimeError("boom in the controller")
        return real_fly(self, progress)

    monkeypatch.setattr(run_options.PreparedRun, "fly", fly)
    out = tmp_path / "rows.csv"
    report = sweep(grid(hop), out)
    assert report.outcomes == {"completed": 2, "error": 2}
    rows = {(r["controller"], r["noise_seed"]): r for r in sweep_rows.read_rows(out)}
    assert rows["lelkov", "0"]["error"] == "RuntimeError: boom in the controller"
    assert rows["lelkov", "0"]["offset_max_m"] == "" and rows["path", "0"]["outcome"] == "completed"
    monkeypatch.setattr(run_options.PreparedRun, "fly", real_fly)
    slow = tmp_path / "slow.csv"
    report = sweep(spec_from(None, [f"mission={hop}"]), slow, wall_timeout_s=1e-3)
    assert report.outcomes == {"wall_timeout": 1}
    assert sweep_rows.read_rows(slow)[0]["reason"].startswith("the run flew longer than")


def test_a_run_that_kills_its_worker_is_a_crashed_row(tmp_path, hop):
    out = tmp_path / "rows.csv"
    report = sweep(grid(hop), out, jobs=2, fly=die_on_lelkov)
    assert report.outcomes == {"completed": 2, "crashed": 2}
    for row in sweep_rows.read_rows(out):
        assert row["outcome"] == ("crashed" if row["controller"] == "lelkov" else "completed")


def test_workers_start_with_a_flights_imports_done_and_the_bench_counts_every_run(hop):
    from sim.sweep_throughput import throughput

    tasks = [RunTask(str(k), (hop, f"--noise={k}")) for k in range(4)]
    with LocalPool(2) as pool:
        pool.start()
        flown = [figures for _, figures in pool.run(tasks, imports_before_flying)]
    assert len({f["pid"] for f in flown}) <= 2 and all(f["outcome"] == "completed" for f in flown)
    # Forked from the fork server that imported them (spawned workers would import them now).
    assert all(all(f["had"].values()) for f in flown), [f["had"] for f in flown]
    figures = throughput(2, (hop,), 4)["local"]
    assert figures["runs"] == 4 and figures["sim_s"] == pytest.approx(4 * flown[0]["sim_time_s"], rel=0.05)
    assert figures["pool_start_s"] > 0 and 0 < figures["cpu_share"] <= 1.05
    # The ratio of the unrounded rates (each shown to 0.1).
    assert figures["speedup"] == pytest.approx(figures["steady_realtime_factor"] / figures["single_realtime_factor"],
                                               rel=0.05)


_WHERE_WORKERS_IMPORT = """
import sim.sweep_pool as sweep_pool

if __name__ == "__main__":
    with sweep_pool.LocalPool(2) as pool:
        executor = pool._new_executor()
        worker = executor.submit(eval, "__import__('sim.sweep_pool').sweep_pool.__file__").result()
    print(sweep_pool.__file__)
    print(worker)
"""


def test_workers_import_what_the_sweep_imports_whatever_its_directory_holds(tmp_path):
    # A sweep started in a directory holding another copy of the package (a source
    # checkout beside an installed build): the fork server must not import that copy.
    shadow = tmp_path / "cwd"
    (shadow / "sim").mkdir(parents=True)
    (shadow / "sim" / "__init__.py").write_text("")
    (shadow / "sim" / "sweep_pool.py").write_text("")
    script = tmp_path / "where.py"
    script.write_text(_WHERE_WORKERS_IMPORT)
    done = subprocess.run([sys.executable, str(script)], check=False, cwd=shadow, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    parent, worker = done.stdout.split()
    assert Path(parent).parent.parent != shadow
    assert worker == parent


def _descendants(pid: int) -> set[int]:
    """Every living process under ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        ppid = int(stat.rpartition(")")[2].split()[1])
        children.setdefault(ppid, []).append(int(entry.name))
    found, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.add(child)
            todo.append(child)
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc for the worker processes")
def test_ctrl_c_leaves_a_valid_csv_and_no_worker(tmp_path, hop):
    out = tmp_path / "rows.csv"
    # A pytest-xdist worker ignores SIGINT, and an ignored SIGINT is inherited through exec:
    # with a handler of our own in place while the sweep starts, it starts with the default,
    # as from a terminal.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        process = subprocess.Popen(hexsim_command("sweep", "--axis", f"mission={hop}", "--axis", "noise_seed=0..999",
                                                  "-j", "2", "--out", str(out), "--no-progress"),
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    finally:
        signal.signal(signal.SIGINT, previous)
    workers: set[int] = set()
    try:
        wait_until(lambda: out.exists() and len(out.read_text().splitlines()) >= 2, 180, "a first row")
        workers = wait_until(lambda: _descendants(process.pid) or None, 30, "the worker processes")
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:  # the sweep did not stop: fail, and leave nothing running
            for pid in workers | {process.pid}:
                with contextlib.suppress(OSError):
                    os.kill(pid, signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):  # a leaked worker may hold the pipes
                process.communicate(timeout=10)
    assert process.returncode == 130, err
    assert "interrupted" in err and "the same command flies the rest" in err
    rows = sweep_rows.read_rows(out)
    assert 1 <= len(rows) < 1000
    assert all(r["outcome"] == "completed" and r["command"].startswith("hexsim run") for r in rows)
    wait_until(lambda: not any(_alive(pid) for pid in workers), 30, "the workers to end")


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc for the worker processes")
def test_a_killed_sweep_leaves_no_worker(tmp_path, hop):
    # SIGKILL: the sweep runs no shutdown at all; its fork server and workers must see it gone.
    out = tmp_path / "rows.csv"
    process = subprocess.Popen(hexsim_command("sweep", "--axis", f"mission={hop}", "--axis", "noise_seed=0..999",
                                              "-j", "2", "--out", str(out), "--no-progress"),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    workers: set[int] = set()
    try:
        wait_until(lambda: out.exists() and len(out.read_text().splitlines()) >= 2, 180, "a first row")
        # The fork server and both workers (at least three processes under the sweep).
        workers = wait_until(lambda: (found := _descendants(process.pid)) and len(found) >= 3 and found or None,
                             30, "the worker processes")
        process.kill()
        process.wait(timeout=10)
        wait_until(lambda: not any(_alive(pid) for pid in workers), 30, "the workers to end")
    finally:
        for pid in workers | {process.pid}:
            if _alive(pid):
                with contextlib.suppress(OSError):
                    os.kill(pid, signal.SIGKILL)
    rows = sweep_rows.read_rows(out)
    assert rows and all(r["outcome"] == "completed" for r in rows)


# --- Dask -----------------------------------------------------------------------------------


def test_a_dask_cluster_flies_the_same_rows_and_a_killed_worker_loses_none(tmp_path, hop, monkeypatch):
    pytest.importorskip("distributed")
    from sim.sweep_dask import DaskPool

    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]))
    local = tmp_path / "local.csv"
    sweep(grid(hop), local)
    out = tmp_path / "dask.csv"
    with DaskPool("local", 2) as pool:
        report = run_sweep(grid(hop), str(out), pool, progress=False,
                           fly=DieOnceThenFly(str(tmp_path), "controller=lelkov;noise_seed=0"))
    assert (tmp_path / "died").exists()  # a worker did die mid-sweep
    assert report.outcomes == {"completed": 4}
    ours = {r["key"]: r for r in sweep_rows.read_rows(local)}
    for row in sweep_rows.read_rows(out):
        assert row["offset_max_m"] == ours[row["key"]]["offset_max_m"]
        assert row["command"] == ours[row["key"]]["command"]


def test_dask_without_distributed_is_one_sentence(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_distributed(name, *args, **kwargs):
        if name == "distributed" or name.startswith("distributed."):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_distributed)
    from sim.sweep_dask import DaskPool

    with pytest.raises(Exception, match=r"pip install 'hexlink\[cluster\]'"):
        DaskPool("local", 1)


# --- pivot tables -----------------------------------------------------------------------------


def test_a_pivot_lays_the_summary_out_one_table_per_other_axis(tmp_path, hop, capsys):
    out = tmp_path / "rows.csv"
    code = main(["sweep", "--axis", f"mission={hop}", "--axis", "controller=path,lelkov", "--axis",
                 "wind=0,0,0/0,3,0", "--axis", "mass_scale=1,1.1", "--pivot", "wind:controller", "--out", str(out),
                 "-j", "1", "--no-progress"])
    capsys.readouterr()
    assert code == 0
    summary = list(csv.DictReader((tmp_path / "rows_summary.csv").read_text(encoding="utf-8").splitlines()))
    text = (tmp_path / "rows_pivot.md").read_text()
    blocks = text.strip().split("\n\n")
    # Two tables (mass_scale 1 and 1.1), each a title, then the rows wind x columns controller.
    titles = [b for b in blocks if b.startswith("mission=")]
    assert [t.split(", ")[1].split(":")[0] for t in titles] == ["mass_scale=1", "mass_scale=1.1"]
    tables = [b for b in blocks if b.startswith("|")]
    assert len(tables) == 2
    for title, table in zip(titles, tables):
        mass = title.split("mass_scale=")[1].split(":")[0]
        lines = table.splitlines()
        assert lines[0] == "| wind | path | lelkov |"
        for line in lines[2:]:
            wind, *cells = [c.strip() for c in line.strip("|").split("|")]
            for controller, cell in zip(("path", "lelkov"), cells):
                group = next(g for g in summary if g["wind"] == wind and g["controller"] == controller
                             and g["mass_scale"] == mass)
                assert float(cell) == pytest.approx(float(group["offset_max_m"]), abs=6e-4)
    assert (tmp_path / "rows_pivot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_pivot_cell_says_how_many_runs_completed():
    from sim import sweep_pivot, sweep_summary

    rows = [{"controller": c, "mission": "a.plan", "outcome": o, "offset_max_m": m}
            for c, o, m in (("path", "completed", "0.5"), ("path", "stuck", "12.0"), ("lelkov", "completed", "0.25"))]
    groups = sweep_summary.summarize(rows, ["mission", "controller"])
    (table,) = sweep_pivot.pivot(groups, "mission", "controller")
    assert table.counts == (((1, 2), (1, 1)),)
    assert sweep_pivot.markdown([table]).splitlines()[-1] == "| a | 12.00 (1/2 completed) | 0.250 |"


@pytest.mark.parametrize(("pivot", "words"), [("mission", "ROWS:COLUMNS"), ("controller:controller", "ROWS:COLUMNS"),
                                              ("mission:wind", "wind is not an axis")])
def test_a_bad_pivot_is_one_sentence_before_any_flight(capsys, tmp_path, hop, pivot, words):
    out = tmp_path / "rows.csv"
    code = main(["sweep", "--axis", f"mission={hop}", "--axis", "controller=path,lelkov", "--pivot", pivot,
                 "--out", str(out), "-j", "1", "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err[-1].startswith("hexsim: error: --pivot") and words in err[-1]
    assert not out.exists()


def test_box_plots_go_sixty_groups_to_a_page(tmp_path):
    from sim import sweep_summary

    rows = [{"controller": f"c{k}", "mission": "a.plan", "outcome": "completed", "offset_max_m": str(0.01 * k + 0.01),
             "offset_mean_m": "0.005"} for k in range(130)]
    groups = sweep_summary.summarize(rows, ["mission", "controller"])
    paths = sweep_summary.write_summary(tmp_path / "rows.csv", groups, "130 groups")
    pages = [p for p in paths if p.suffix == ".png"]
    assert [p.name for p in pages] == ["rows_box.png", "rows_box_2.png", "rows_box_3.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pages)
