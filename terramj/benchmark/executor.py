"""One executor for many independent runs: a local process pool, a local Ray instance over
the machine's cores (the ``ray`` extra) or a Ray cluster by address; ``terramj compare`` and
``terramj tune`` both go through :func:`run_tasks`.

A task is a tuple of arguments of a module-level function (it travels to the workers by
name). The results come back in the tasks' order whatever order they finish in, so they do
not depend on the backend or the number of workers. An interruption (Ctrl-C, SIGTERM)
stops every worker before it propagates.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import os
import signal

from terramj.util.interrupts import interruption
from terramj.util.names import check_name

__all__ = [
    "BACKENDS",
    "choose_backend",
    "process_pool",
    "ray_session",
    "run_tasks",
    "worker_count",
]

#: Where the runs go.
BACKENDS = ("ray", "processes")


def choose_backend(backend: str | None, address: str | None = None) -> str:
    """``"ray"`` or ``"processes"``: the one asked for, else Ray where it is installed."""
    if backend is not None:
        check_name("backend", backend, BACKENDS)
    else:
        try:
            import ray  # noqa: F401
        except ImportError:
            backend = "processes"
        else:
            backend = "ray"
    if address is not None and backend != "ray":
        raise ValueError("address (a Ray cluster) needs the ray backend")
    return backend


def worker_count(workers: int | None, tasks: int | None = None) -> int:
    """``workers`` (default: the machine's cores), at least 1 and at most ``tasks``."""
    n = max(1, int(workers or os.cpu_count() or 1))
    return min(n, tasks) if tasks else n


def _worker_signals():
    """In a worker: Ctrl-C is the parent's to handle (it stops the workers), SIGTERM ends the
    worker at once (the default action, not the command line's interruption handler)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _call(function, task):
    return function(*task)


#: The pool of the :func:`process_pool` block the calls are in (None outside one).
_SHARED: dict = {"pool": None}


def _new_pool(workers: int):
    return concurrent.futures.ProcessPoolExecutor(max_workers=workers, initializer=_worker_signals)


@contextlib.contextmanager
def process_pool(workers: int):
    """One local process pool of ``workers`` for every :func:`run_tasks` call inside on the
    processes backend: its workers keep what they loaded (the compiled kernels, the first
    plans they made: ``experiment.loop``'s plan cache) from one call to the next, as the
    generations of a tuning want (each call made a pool of its own before, so every
    generation planned its training seeds anew: about 1.2 s a plan). The results are the
    same (a cached plan is the plan). Nested blocks share the outer pool."""
    if _SHARED["pool"] is not None or workers <= 1:
        yield
        return
    _SHARED["pool"] = pool = _new_pool(workers)
    try:
        yield
    finally:
        _SHARED["pool"] = None
        pool.shutdown()


def _on_processes(function, tasks, workers, report):
    shared = _SHARED["pool"]
    pool = shared or _new_pool(workers)
    try:
        futures = {pool.submit(function, *task): i for i, task in enumerate(tasks)}
        for future in concurrent.futures.as_completed(futures):
            report(futures[future], future.result())
    except BaseException:  # interrupted (Ctrl-C, SIGTERM): no worker outlives the call
        workers_left = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in workers_left:
            process.terminate()
        for process in workers_left:
            process.join(timeout=5.0)
        if shared is not None:  # its workers are gone: the block's later calls make their own
            _SHARED["pool"] = None
        raise
    if shared is None:
        pool.shutdown()


def _remembered(handler, received):
    """``handler`` for SIGTERM, noting in ``received`` that the signal came."""

    def on_signal(signum, frame):
        received.append(signum)
        return handler(signum, frame)

    return on_signal


@contextlib.contextmanager
def ray_session(workers: int, address: str | None = None):
    """A Ray instance for the calls inside: a local one over ``workers`` cores, or the
    cluster at ``address``; one already initialized is used as it is (and left running).
    Yields the SIGTERMs received meanwhile, the caller's handler of them and whether the
    session is this call's own (shut down at its end)."""
    import ray

    own = not ray.is_initialized()
    handler, terminated = signal.getsignal(signal.SIGTERM), []
    if own:
        options = {"address": address} if address else {"num_cpus": workers}
        ray.init(include_dashboard=False, log_to_driver=False, **options)
        if callable(handler):  # Ray's core aborts on SIGTERM: the caller's handler instead
            signal.signal(signal.SIGTERM, _remembered(handler, terminated))
    try:
        yield terminated, handler, own
    finally:
        if own:
            try:
                ray.shutdown()
            except Exception:  # a core worker that the SIGTERM already stopped
                if not terminated:
                    raise
            if callable(handler):
                signal.signal(signal.SIGTERM, handler)


def _on_ray(function, tasks, workers, address, report):
    import ray

    with ray_session(workers, address) as (terminated, handler, own):
        remote = ray.remote(num_cpus=1)(_call)
        refs = {remote.remote(function, task): i for i, task in enumerate(tasks)}
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    report(refs[ref], ray.get(ref))
        except BaseException as exc:
            # a session of our own ends with ray.shutdown, which stops its tasks (a local
            # instance's workers, a cluster's tasks of this job); cancelling them first
            # races with their completion in Ray's core, whose check then aborts the
            # process ("Tried to complete task that was not pending", seen under SIGTERM)
            for ref in () if own else pending:
                try:
                    ray.cancel(ref, force=True)
                except Exception:  # after a SIGTERM Ray's core may be going already
                    if not terminated:
                        raise
            # after a SIGTERM whatever Ray raised (our signal re-raised as a plain
            # interrupt, or an error of a core worker it stopped) means the signal: the
            # caller's handler says what it means
            if terminated and (type(exc) is KeyboardInterrupt or interruption(exc) is None):
                handler(signal.SIGTERM, None)
            raise


def run_tasks(
    function, tasks, workers=None, backend=None, address=None, progress=None, journal=None
) -> list:
    """``function(*task)`` of every task, in the tasks' order: on Ray (a local instance over
    ``workers`` cores, or the cluster at ``address``), a local process pool, or in this
    process (one worker). ``progress(done, total)`` after each task. With a ``journal``
    (:class:`~terramj.benchmark.journal.Journal`) each result is recorded as it comes, and
    the tasks it holds already are not run again."""
    tasks = list(tasks)  # each reported by its index: two tasks may be equal
    results = {}
    if journal is not None:
        for i, task in enumerate(tasks):
            key = journal.key(task)
            if key in journal.done:
                results[i] = journal.done[key]
    pending = [i for i in range(len(tasks)) if i not in results]
    workers = worker_count(workers, len(pending))
    backend = choose_backend(backend, address)

    def report(k, result):
        i = pending[k]
        results[i] = result
        if journal is not None:
            journal.add(tasks[i], result)
        if progress is not None:
            progress(len(results), len(tasks))

    todo = [tasks[i] for i in pending]
    if results and progress is not None:
        progress(len(results), len(tasks))
    if backend == "ray" and (workers > 1 or address) and todo:
        _on_ray(function, todo, workers, address, report)
    elif workers > 1 and todo:
        _on_processes(function, todo, workers, report)
    else:
        for k, task in enumerate(todo):
            report(k, function(*task))
    return [results[i] for i in range(len(tasks))]
