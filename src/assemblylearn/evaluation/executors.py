"""Where a campaign's subjects run: a process pool on this machine, or Ray (on a cluster
or a local Ray). Both run the same tasks (``campaign.run_subject``, and with lending
``campaign.prepare_subject``) in the same order of dependence, so both give the same
results, whatever the worker count."""

from __future__ import annotations

import os
import signal
from collections.abc import Callable, Hashable, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import TYPE_CHECKING, Any, TypeVar

from assemblylearn.evaluation.priors import waves
from assemblylearn.evaluation.results import SubjectResult
from assemblylearn.workers import die_with_parent

if TYPE_CHECKING:
    from assemblylearn.evaluation.campaign import CampaignConfig

Task = Callable[[str, "CampaignConfig", int], Any]
Progress = Callable[[SubjectResult], None] | None

RUN, PREPARE = "run", "prepare"
H = TypeVar("H", bound=Hashable)


def drive(cfg: CampaignConfig, submit: Callable[[str, int], H],
          first_done: Callable[[set[H]], tuple[H, Any]], results: list[SubjectResult],
          progress: Progress) -> None:
    """The subjects' tasks on an executor (``submit`` a task, wait for the ``first_done``):
    each wave's ``run_subject`` once the waves before it have finished, which it borrows
    from, and meanwhile the next wave's ``prepare_subject``, which borrows nothing, so that
    no worker waits for the wave's last subject. The tasks are what they are without the
    waves, so the results do not depend on the worker count."""
    order = waves(cfg.subjects, cfg.lend_wave)
    running: dict[H, tuple[str, int]] = {}
    preparing: set[int] = set()
    waiting: set[int] = set()  # of the current wave, to run once prepared

    def start(kind: str, i: int) -> None:
        running[submit(kind, i)] = (kind, i)

    def begin(w: int) -> set[int]:
        for i in order[w]:
            if i in preparing:
                waiting.add(i)
            else:
                start(RUN, i)
        if cfg.lend_wave and w + 1 < len(order):
            for j in order[w + 1]:
                preparing.add(j)
                start(PREPARE, j)
        return set(order[w])

    w = 0
    left = begin(0)
    while running:
        handle, value = first_done(set(running))
        kind, i = running.pop(handle)
        if kind == PREPARE:
            preparing.discard(i)
            if i in waiting:
                waiting.discard(i)
                start(RUN, i)
            continue
        results.append(value)
        if progress:
            progress(value)
        left.discard(i)
        if not left and w + 1 < len(order):
            w += 1
            left = begin(w)


def _pool_worker(parent: int) -> None:
    """A campaign worker: it ends with its parent, and a terminal's Ctrl-C (sent to the
    whole process group) is the parent's to handle, not a traceback in every worker."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent)


def run_on_pool(tasks: Mapping[str, Task], root: str, cfg: CampaignConfig, workers: int,
                results: list[SubjectResult], progress: Progress) -> None:
    """The subjects on a process pool, appending to ``results`` as they finish. On SIGINT
    the queued subjects are not started and the running ones are stopped at once: their
    trial stores are written before and after every trial, so a stopped trial is run again
    on resume and nothing is half-written."""
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_pool_worker,
                               initargs=(os.getpid(),))

    def submit(kind: str, i: int) -> Future[Any]:
        return pool.submit(tasks[kind], root, cfg, i)

    def first_done(pending: set[Future[Any]]) -> tuple[Future[Any], Any]:
        fut = next(iter(wait(pending, return_when=FIRST_COMPLETED).done))
        return fut, fut.result()

    try:
        drive(cfg, submit, first_done, results, progress)
    except KeyboardInterrupt:
        procs = list(getattr(pool, "_processes", {}).values())
        for proc in procs:
            proc.terminate()
        for proc in procs:  # gone before the caller looks at what finished
            proc.join(timeout=2.0)
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=2.0)
        # the calls still queued for the workers are dropped, not flushed at exit: with its
        # readers gone the queue's feeder thread could block the interpreter's exit
        queue = getattr(pool, "_call_queue", None)
        if queue is not None:
            queue.cancel_join_thread()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def run_on_ray(tasks: Mapping[str, Task], root: str, cfg: CampaignConfig, workers: int,
               address: str | None, progress: Progress) -> list[SubjectResult]:
    """The same subject tasks as Ray remote functions (on a cluster at ``address``, or on a
    local Ray; an already initialised Ray is used as it is). Every worker must be able to
    import this package and reach the run directory (a shared file system on a cluster)."""
    import ray

    started = False
    if not ray.is_initialized():
        if address is None:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
        started = True
    try:
        remote = {kind: ray.remote(num_cpus=1)(f) for kind, f in tasks.items()}

        def submit(kind: str, i: int) -> Any:
            return remote[kind].remote(root, cfg, i)

        def first_done(pending: set[Any]) -> tuple[Any, Any]:
            ready, _ = ray.wait(list(pending), num_returns=1)
            return ready[0], ray.get(ready[0])

        results: list[SubjectResult] = []
        drive(cfg, submit, first_done, results, progress)
        return results
    finally:
        if started:
            ray.shutdown()
