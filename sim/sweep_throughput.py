"""How fast a sweep's pool flies: ``hexlink bench``'s ``sweep_throughput`` and ``dask_throughput``.

Throughput is sim seconds flown per wall second. :func:`pool_throughput` flies the same
``runs`` tasks (``hexsim run`` command lines) on a pool and compares them with one task
flown alone in this process, which is the issue's reference (issue 14: a pool of 2 on a
2-core machine should fly at least 0.85 x 2 times one run's rate). What each figure includes:

* ``single_realtime_factor``: one task flown here with nothing else of ours running, its sim
  time over the wall time of everything a worker does for a task (parsing its command
  line, loading the mission, building the controller, the flight, the figures); flown
  before the pool and again after it, and the faster of the two kept (the least disturbed
  by the machine's other work, so the ratios below are not flattered).
* ``pool_start_s``: making the pool and waiting until every worker answers (for the local
  pool: the fork server's start and imports the first time, then one fork per worker; for
  Dask: the local cluster, its scheduler, its spawned workers, each worker's imports).
* ``steady_realtime_factor``: the runs' sim time over the wall time from the first task
  handed out to the last figures back, on the started pool: what a sweep long enough to
  hide the start flies at. It includes everything per task (the tasks' and figures' trips
  between processes, the tail where one worker has finished and the other has not);
  ``speedup`` is it over ``single_realtime_factor``.
* ``cold_realtime_factor``: the same sim time over start plus runs (what this short sweep
  saw from the command to its last row); ``cold_speedup`` its ratio.
* ``cpu_share``: the flights' CPU time (each worker's thread, :func:`time.thread_time`) over
  ``jobs`` times the steady wall time: how much of its cores the pool got; on a machine
  shared with other work this, not our code, bounds ``speedup``. ``single_cpu_share`` is
  the same of the lone run (of its one core), so that, but for the trips between
  processes, ``speedup = jobs x (cpu_share / single_cpu_share) / cpu_per_run_ratio``.
* ``cpu_per_run_ratio``: a run's CPU time on the pool over the same on its own: above 1
  when two runs side by side slow each other (shared caches, a hypervisor's cores).
* ``load_average``: the machine's 1-minute load average before and after (2 cores).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence

from sim.sweep_pool import LocalPool, RunTask, fly_task

__all__ = ["fly_timed", "throughput"]


def fly_timed(task: RunTask) -> dict:
    """:func:`~sim.sweep_pool.fly_task` with ``cpu_s``, the CPU time of the thread that
    flew it, and ``task_wall_s``, the wall time of the whole task (a bench's figures only:
    sweeps write :data:`~sim.sweep_pool.FIGURES`)."""
    wall0, cpu0 = time.perf_counter(), time.thread_time()
    figures = fly_task(task)
    figures["cpu_s"] = time.thread_time() - cpu0
    figures["task_wall_s"] = time.perf_counter() - wall0
    return figures


def _load() -> float:
    return round(os.getloadavg()[0], 2)


def _single(task: RunTask) -> tuple[float, float, float]:
    """(realtime factor, CPU seconds per sim second, share of a core) of ``task`` flown here."""
    figures = fly_timed(task)
    sim_s = figures["sim_time_s"] or 0.0
    return sim_s / figures["task_wall_s"], figures["cpu_s"] / sim_s, figures["cpu_s"] / figures["task_wall_s"]


def _on_pool(make_pool: Callable[[], object], tasks: Sequence[RunTask], jobs: int) -> dict:
    t0 = time.perf_counter()
    with make_pool() as pool:  # type: ignore[attr-defined]
        pool.start()
        t1 = time.perf_counter()
        flown = [figures for _, figures in pool.run(tasks, fly_timed)]
        t2 = time.perf_counter()
    bad = [f for f in flown if f["outcome"] in ("error", "crashed", "wall_timeout")]
    if bad:
        raise RuntimeError(f"a benchmark run failed: {bad[0]['outcome']} {bad[0]['error']}")
    sim_s = sum(f["sim_time_s"] or 0.0 for f in flown)
    cpu_s = sum(f["cpu_s"] for f in flown)
    return {"pool_start_s": t1 - t0, "steady_wall_s": t2 - t1, "sim_s": sim_s, "cpu_s": cpu_s,
            "steady_rate": sim_s / (t2 - t1), "cold_rate": sim_s / (t2 - t0),
            "cpu_share": cpu_s / (jobs * (t2 - t1)), "cpu_per_sim_s": cpu_s / sim_s}


def _figures(measured: dict, single: tuple[float, float, float], jobs: int, runs: int,
             loads: tuple[float, float]) -> dict:
    single_rate, single_cpu, single_share = single
    return {"jobs": jobs, "runs": runs, "sim_s": round(measured["sim_s"], 1),
            "single_realtime_factor": round(single_rate, 1),
            "single_cpu_share": round(single_share, 2),
            "pool_start_s": round(measured["pool_start_s"], 2),
            "steady_wall_s": round(measured["steady_wall_s"], 2),
            "steady_realtime_factor": round(measured["steady_rate"], 1),
            "speedup": round(measured["steady_rate"] / single_rate, 2),
            "cold_realtime_factor": round(measured["cold_rate"], 1),
            "cold_speedup": round(measured["cold_rate"] / single_rate, 2),
            "cpu_share": round(measured["cpu_share"], 2),
            "cpu_per_run_ratio": round(measured["cpu_per_sim_s"] / single_cpu, 2),
            "load_average": list(loads)}


def _make(kind: str, jobs: int) -> Callable[[], object]:
    if kind == "dask":
        from sim.sweep_dask import DaskPool

        return lambda: DaskPool("local", jobs)
    return lambda: LocalPool(jobs)


def throughput(jobs: int, argv: Sequence[str], runs: int, pools: Sequence[str] = ("local",)) -> dict:
    """``runs`` flights of ``argv`` (``hexsim run`` options, noise seeds 0 .. runs - 1
    appended) on each of ``pools`` in turn ("local": a :class:`~sim.sweep_pool.LocalPool` of
    ``jobs`` workers; "dask": a local Dask cluster of ``jobs`` workers), back to back,
    against the first of them flown alone here before and after: each pool's figures by
    name (the module docstring says what each includes), and with both, ``dask_over_pool``,
    the ratio of their steady throughputs (issue 14's goal: at least 0.8) and
    ``dask_over_pool_cold`` that of their cold ones."""
    tasks = [RunTask(str(k), (*argv, f"--noise={k}")) for k in range(runs)]
    load0 = _load()
    before = _single(tasks[0])
    measured = {kind: _on_pool(_make(kind, jobs), tasks, jobs) for kind in pools}
    after = _single(tasks[0])
    loads = (load0, _load())
    single = max(before, after)  # the faster of the two (its rate first), with its own CPU figures
    out: dict = {kind: _figures(m, single, jobs, runs, loads) for kind, m in measured.items()}
    if "local" in measured and "dask" in measured:
        out["dask_over_pool"] = round(measured["dask"]["steady_rate"] / measured["local"]["steady_rate"], 2)
        out["dask_over_pool_cold"] = round(measured["dask"]["cold_rate"] / measured["local"]["cold_rate"], 2)
    return out
