"""Where independent tasks run: in this process, in a local process pool, or on Ray.

The long commands split their work into independent tasks (``dataset build`` one per
mesh, ``evaluate`` and ``grasp evaluate`` one per object) and hand them to
:func:`map_tasks`, which runs them on one of two engines:

``local``
    One worker runs the tasks in this process; several run them in a
    :mod:`multiprocessing` pool on this machine (forked on Linux).
``ray``
    Ray tasks (Moritz et al., "Ray: A Distributed Framework for Emerging AI
    Applications", OSDI 2018): a Ray started on this machine with ``workers`` CPUs, or the
    running cluster at ``address`` (``ray start --head`` on one node, ``ray start
    --address HEAD:6379`` on the others).  A task whose worker process or node dies is
    rerun by Ray (``max_retries``); an exception raised by the task itself is not retried,
    it is the task's answer and is raised here.

Either way the results come back to this process, which alone writes files: a worker on
another node cannot write the driver's disk, and a result that is written only once it is
back cannot be lost with a worker.  Tasks must be picklable and must not depend on which
process runs them (every draw seeded by the task), so both engines give the same results.
Ray is an optional dependency (``pip install 'visuotactile[cluster]'``).
"""
from __future__ import annotations

import logging
import os
import sys
from typing import Callable, Iterable, Iterator, Optional

from .errors import InputError

__all__ = ["ENGINES", "RAY_MISSING", "MAX_RETRIES", "check_engine", "map_tasks",
           "map_objects"]

#: the engines :func:`map_tasks` runs tasks on
ENGINES = ("local", "ray")
#: the one-line answer to ``--engine ray`` where Ray is not installed
RAY_MISSING = "--engine ray needs Ray, which is not installed: pip install 'visuotactile[cluster]'"
#: times Ray reruns a task whose worker died before giving up
MAX_RETRIES = 3


def check_engine(engine: str, workers: Optional[int] = None,
                 address: Optional[str] = None) -> None:
    """Refuse an engine that cannot run, before any work is done.

    Raises
    ------
    InputError
        For an unknown engine, fewer than one worker, ``address`` without Ray, or Ray not
        installed.
    """
    if engine not in ENGINES:
        raise InputError(f"unknown engine {engine!r}; expected one of {', '.join(ENGINES)}")
    if workers is not None and workers < 1:
        raise InputError(f"--workers must be at least 1; got {workers}")
    if address is not None and engine != "ray":
        raise InputError("--address is the address of a Ray cluster: use it with --engine ray")
    if engine == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise InputError(RAY_MISSING) from None


def map_tasks(func: Callable, tasks: Iterable, engine: str = "local",
              workers: Optional[int] = None, address: Optional[str] = None,
              max_retries: int = MAX_RETRIES) -> Iterator[tuple]:
    """Run ``func`` on every task and yield ``(index, func(task))`` as each one finishes.

    Parameters
    ----------
    func : callable
        A module-level function of one argument (sent by pickle to the workers).
    tasks : iterable
        The tasks; ``index`` is a task's position in it.
    engine : {"local", "ray"}
    workers : int, optional
        Local: worker processes (default: the CPU count; 1 runs the tasks here, in order).
        Ray on this machine: the CPUs it may use (default: all).  Ignored with ``address``,
        where the cluster's CPUs are used.
    address : str, optional
        A running Ray cluster (``HOST:PORT``, ``auto``, or a ``ray://`` client address).
    max_retries : int
        Ray: reruns of a task whose worker died.

    Yields
    ------
    tuple
        ``(index, result)``, in the order the tasks finish.
    """
    check_engine(engine, workers, address)
    tasks = list(tasks)
    if not tasks:
        return      # a fully resumed job starts no workers (nor Ray)
    if engine == "ray":
        yield from _ray_map(func, tasks, workers, address, max_retries)
        return
    workers = workers or os.cpu_count() or 1
    if workers <= 1 or len(tasks) <= 1:
        for i, task in enumerate(tasks):
            yield i, func(task)
        return
    import multiprocessing as mp
    # fork is fastest on Linux; spawn where fork is unsafe or unavailable.
    ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
    pool = ctx.Pool(min(workers, len(tasks)))
    try:
        yield from pool.imap_unordered(_Indexed(func), enumerate(tasks))
    finally:
        pool.terminate()
        pool.join()


class _Indexed:
    """``func`` of an ``(index, task)`` pair, keeping the index (picklable, unlike a lambda)."""

    def __init__(self, func):
        self.func = func

    def __call__(self, item):
        index, task = item
        return index, self.func(task)


def map_objects(func: Callable, tasks: list, cases_of: Callable, engine: str = "local",
                workers: Optional[int] = None, address: Optional[str] = None,
                on_case: Optional[Callable] = None, progress: bool = False,
                desc: Optional[str] = None) -> list:
    """Run one task per object and return their results in object order, saving as they come.

    This is the loop the evaluations share (``evaluate``, ``grasp evaluate``): the tasks
    run on :func:`map_tasks`, and ``on_case`` (the resume file's writer) is given every
    case finished so far, so an interrupted run loses at most what was in progress. Where
    the tasks run in this process it is called after every view (each task calls its
    ``on_view`` with its own cases so far); where they run elsewhere, after every object.

    Parameters
    ----------
    func : callable
        The task function; it takes one task and calls ``task["on_view"](cases)``, where
        that is not None, after each view.
    tasks : list of dict
        One per object, in object order; each gains its ``"on_view"``.
    cases_of : callable
        ``result -> list`` of the cases in one task's result.
    engine, workers, address
        As in :func:`map_tasks`; the local default is one worker (this process), and a Ray
        started here takes every CPU.
    on_case : callable, optional
        Called with the list of every case finished so far.
    progress : bool
        Show a progress bar, one step an object.
    desc : str, optional
        The progress bar's label.

    Returns
    -------
    list
        ``func(task)`` for every task, in the tasks' order.
    """
    from tqdm import tqdm

    finished: list = []
    in_process = engine == "local" and (workers or 1) <= 1
    for task in tasks:
        task["on_view"] = ((lambda cases: on_case(finished + cases))
                           if in_process and on_case is not None else None)
    results = [None] * len(tasks)
    bar = tqdm(total=len(tasks), unit="mesh", disable=not progress, desc=desc)
    n_workers = workers or (None if engine == "ray" else 1)
    for i, result in map_tasks(func, tasks, engine, n_workers, address):
        results[i] = result
        finished.extend(cases_of(result))
        if on_case is not None and not in_process:
            on_case(list(finished))
        bar.update(1)
    bar.close()
    return results


def _ray_map(func, tasks, workers, address, max_retries) -> Iterator[tuple]:
    import ray
    from ray.exceptions import RayTaskError

    started = not ray.is_initialized()
    if started:
        quiet = dict(include_dashboard=False, logging_level=logging.WARNING,
                     log_to_driver=True)
        if address is not None:
            ray.init(address=address, logging_level=logging.WARNING)
        else:
            ray.init(num_cpus=workers, **quiet)
    remote = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=False)(func)
    pending = {remote.remote(task): i for i, task in enumerate(tasks)}
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                index = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except RayTaskError as exc:
                    # the task's own exception (an InputError stays one), without Ray's
                    # remote traceback wrapped around it
                    raise (exc.cause if isinstance(exc.cause, BaseException) else exc) from None
                yield index, result
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()
