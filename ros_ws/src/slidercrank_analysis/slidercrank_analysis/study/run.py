"""Running a study: one task (the lockstep closed loop, then the report's figures of merit), in
this process or on Dask distributed, each result written as it finishes (:mod:`.store`)."""

from __future__ import annotations

import gc
import itertools
import sys
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from slidercrank_analysis.analysis import analyse, run_data_from_samples
from slidercrank_analysis.lockstep import run_lockstep_offline
from slidercrank_analysis.study.spec import SECTIONS, Study, Task, build_table, figures_of_merit
from slidercrank_analysis.study.store import Store

#: How long ``--scheduler`` may take to answer [s].
CONNECT_TIMEOUT_S = 3.0


class ClusterError(RuntimeError):
    """The Dask scheduler given did not answer."""


#: Tasks kept in flight per Dask worker.
IN_FLIGHT_PER_WORKER = 4

#: Dask configuration of the embedded LocalCluster's workers (no statistical profiler).
WORKER_CONFIG = {"distributed.worker.profile.enabled": False}


def run_task(spec: Mapping[str, Any]) -> dict[str, Any]:
    """Run one task: the lockstep closed loop, then the report's figures of merit.

    Never raises: a failure is returned as ``{"error": ..., "traceback": ...}`` so that it is
    recorded with the task's parameters and the other tasks go on.
    """
    t0 = time.process_time()
    # The run's 10^4-10^5 samples are acyclic and live until its figures are taken: the cyclic
    # collector would only walk them again and again (about a tenth of a task's CPU). Whatever
    # cycles the task leaves are collected once the collector is on again.
    collecting = gc.isenabled()
    gc.disable()
    try:
        p = spec["params"]
        tables = {s: build_table(s, p[s]) for s in SECTIONS}
        plant = tables["plant"]
        run = run_lockstep_offline(
            plant,
            tables["imperfection"],
            tables["node"],
            tables["controller"],
            int(spec["steps"]),
        )
        data = run_data_from_samples(run.samples, run.commands, run.events, plant)
        result = figures_of_merit(analyse(data, cycles=int(spec["cycles"])), spec["outputs"])
    except Exception as exc:  # every failure is reported, none stops the study
        return {
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc(),
            "cpu_s": time.process_time() - t0,
        }
    finally:
        if collecting:
            gc.enable()
    result["cpu_s"] = time.process_time() - t0
    return result


def _progress(total: int, initial: int, desc: str, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        desc=desc,
        unit="run",
        mininterval=1.0,
        disable=not enabled,
        file=sys.stderr,
        dynamic_ncols=True,
    )


def _dashboard_available() -> bool:
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return False
    return True


def _warm_up() -> None:
    import slidercrank_analysis.study.run  # noqa: F401 - the worker imports the task's modules once


def run_serial(
    todo: Sequence[Task],
    on_result: Callable[[Task, dict[str, Any]], None],
    started: Callable[[Task], None] = lambda _task: None,
) -> None:
    """Run the tasks one after the other in this process (``--serial``, no Dask).

    :param started: called before each task.
    """
    for task in todo:
        started(task)
        on_result(task, run_task(task.spec))


def connect(scheduler: str) -> Any:
    """A Dask client of the cluster at ``scheduler`` (``tcp://HOST:PORT``).

    :raises ClusterError: no scheduler answered within :data:`CONNECT_TIMEOUT_S`.
    """
    from dask.distributed import Client

    try:
        return Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except Exception as exc:  # OSError, TimeoutError, a malformed address ...
        raise ClusterError(
            f"--scheduler {scheduler}: no Dask scheduler answered within "
            f"{CONNECT_TIMEOUT_S:g} s ({type(exc).__name__}: {exc})"
        ) from None


def run_dask(
    todo: Sequence[Task],
    on_result: Callable[[Task, dict[str, Any]], None],
    *,
    workers: int = 2,
    scheduler: str | None = None,
    log: Callable[[str], None] = print,
    ready: Callable[[], None] = lambda: None,
    client: Any = None,
) -> None:
    """Run the tasks on Dask distributed: an embedded LocalCluster (``workers`` processes, one
    thread each) or the cluster at ``scheduler`` (``tcp://HOST:PORT``).

    :param ready: called once the cluster is up, before the first task is submitted.
    :param client: a client of ``scheduler`` already connected (:func:`connect`); closed here.
    """
    import logging

    import dask
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if client is None and scheduler is None:
        dashboard = ":0" if _dashboard_available() else None
        # The workers' statistical profiler samples the task's stack every 10 ms from a thread
        # of its own, about 5 % of a task's CPU; the embedded cluster's dashboard goes without.
        with dask.config.set(WORKER_CONFIG):
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=dashboard,
                silence_logs=logging.ERROR,
            )
        client = Client(cluster)
    elif client is None:
        client = connect(str(scheduler))
    try:
        info = client.scheduler_info()
        where = scheduler or f"embedded LocalCluster ({workers} processes x 1 thread)"
        log(f"[study] Dask: {where}, {len(info['workers'])} workers")
        if "dashboard" in info.get("services", {}):
            log(f"[study] Dask dashboard: {client.dashboard_link}")
        elif _dashboard_available():
            log("[study] Dask dashboard unavailable (the scheduler serves none)")
        else:
            log("[study] Dask dashboard unavailable (bokeh is not installed)")
        client.run(_warm_up)  # imports on every worker, so runs/s excludes them
        ready()
        # A bounded window of tasks in flight: the scheduler holds a few per worker, not 10^5
        # task specs, and a stopped study loses only those.
        window = max(4, IN_FLIGHT_PER_WORKER * max(1, len(info["workers"])))
        pending = iter(todo)
        by_key: dict[str, Task] = {}

        def submit(n: int) -> list[Any]:
            futures = []
            for task in itertools.islice(pending, n):
                key = f"slidercrank-study-{task.id}"
                futures.append(client.submit(run_task, task.spec, key=key, pure=False))
                by_key[key] = task
            return futures

        running = as_completed(submit(window))
        for fut in running:
            task = by_key.pop(fut.key)
            try:
                result = fut.result()
            except Exception as exc:  # a lost worker fails one task
                result = {"error": f"{type(exc).__name__}: {exc}", "traceback": ""}
            fut.release()
            on_result(task, result)
            for nxt in submit(1):
                running.add(nxt)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


@dataclass
class Outcome:
    """What a study run did."""

    total: int
    skipped: int
    ran: int
    failed: list[dict[str, Any]]
    table: Any
    wall_s: float


def run_study(
    study: Study,
    out: Path,
    *,
    serial: bool = False,
    workers: int = 2,
    scheduler: str | None = None,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> Outcome:
    """Run every task of ``study`` not yet in ``out``, writing each as it finishes.

    The folder is created once the tasks can run (an unreachable scheduler leaves nothing).

    :raises StudyFolderError: ``out`` is another study's folder (see :meth:`Store.check`).
    :raises ClusterError: the scheduler did not answer.
    """
    store = Store(out)
    resumed = store.check(study)
    done = store.done()
    todo = [t for t in study.tasks if t.id not in done]
    skipped = len(study.tasks) - len(todo)
    # An existing cluster is reached first: if it does not answer, nothing is printed or made.
    client = connect(scheduler) if scheduler is not None and todo and not serial else None
    log(
        f"[study] {study.name}: {len(study.tasks)} tasks of {study.duration:g} s, "
        f"{skipped} already done, {len(todo)} to run -> {out}"
        + (f" (resuming {resumed})" if resumed else "")
    )
    bar = _progress(len(study.tasks), skipped, study.name, progress)
    failed_now = 0

    def on_result(task: Task, result: dict[str, Any]) -> None:
        nonlocal failed_now
        store.write(task, result)
        if "error" in result:
            failed_now += 1
            bar.write(f"[study] task {task.index} failed ({task.labels}): {result['error']}")
        bar.update(1)

    t0 = time.monotonic()

    def ready() -> None:  # runs/s without the cluster's start-up
        nonlocal t0
        store.create(study)
        t0 = time.monotonic()
        bar.reset(len(study.tasks))
        bar.update(skipped)
        bar.set_postfix_str(f"running the first tasks of {study.duration:g} s")

    try:
        if not todo:
            store.create(study)
        elif serial:
            store.create(study)
            run_serial(
                todo,
                on_result,
                lambda task: bar.set_postfix_str(f"task {task.index} running", refresh=True),
            )
        else:
            run_dask(
                todo,
                on_result,
                workers=workers,
                scheduler=scheduler,
                log=bar.write,
                ready=ready,
                client=client,
            )
    finally:
        bar.close()
    wall = time.monotonic() - t0
    table = store.collect(study)
    ids = {t.id for t in study.tasks}
    failed = store.failures(ids - set(table.column("task_id").to_pylist()))
    return Outcome(len(study.tasks), skipped, len(todo), failed, table, wall)
