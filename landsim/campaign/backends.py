"""Where a campaign's episodes are flown: a local process pool (the default)
or Ray tasks (a local Ray instance or a cluster).

Both take the spec and a list of episodes and yield one row per episode, in
the order they finish; the workers stay up between two ``run`` calls (the
failure search flies batch after batch) until ``close``. Neither decides anything about an episode: its row
is :func:`landsim.campaign.episode.fly` of the spec and the episode, so the
results are the same whatever the backend and the worker count.

Local pool: ``concurrent.futures.ProcessPoolExecutor`` with *spawn* workers
(EGL, which renders the camera images, does not survive ``fork``; spawn also
gives every worker the same clean start). Episodes go out in small chunks
(a few per task) to keep the pool's overhead per episode small while the
progress bar still moves. A worker that dies (killed, out of memory, a crash
in native code) breaks the pool: the episodes it may have been flying are
retried one at a time in a fresh single-worker pool, so the one that kills
its worker is found; after :data:`MAX_ATTEMPTS` deaths it gets an ``error``
row saying so. No episode is lost or flown into two rows. Workers exit when
the driver process disappears (a SIGKILL to the driver), instead of waiting
for work forever.

Ray: the same chunks as Ray tasks; Ray itself retries a task whose worker
died (``max_retries``), so ``run_attempts`` stays 1 there (Ray does not say
how many tries a task took). Ray is an optional extra (``pip install
'.[cluster]'``); starting a local Ray instance takes about 5 s.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import threading
import time
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from landsim.campaign.episode import fly
from landsim.campaign.spec import CampaignSpec, Episode

__all__ = ["BACKENDS", "MAX_ATTEMPTS", "LocalBackend", "RayBackend", "make_backend", "chunk_size"]

BACKENDS = ("local", "ray")
#: Worker deaths after which an episode is given up (an ``error`` row).
MAX_ATTEMPTS = 3


def chunk_size(n_episodes: int, workers: int, loop: str) -> int:
    """Episodes per task: 1 for rendered episodes (seconds each), else enough
    to amortise the task overhead while every worker gets >= 4 tasks."""
    if loop == "rendered":
        return 1
    return max(1, min(8, n_episodes // (4 * max(workers, 1))))


def _chunks(episodes: list[Episode], size: int) -> list[list[Episode]]:
    return [episodes[i:i + size] for i in range(0, len(episodes), size)]


# ------------------------------------------------------------------ local pool
_SPEC: CampaignSpec | None = None
_STARTED = None  # the queue on which a worker says which chunk it begins


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(1.0)
        if os.getppid() != parent:  # the driver is gone: nobody will read our results
            os._exit(0)


def _init_worker(spec: CampaignSpec, parent: int, started) -> None:
    global _SPEC, _STARTED
    _SPEC, _STARTED = spec, started
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True, name="landsim-parent-watch").start()


def _fly_chunk(chunk_id: int, chunk: list[Episode]) -> list[dict[str, Any]]:
    assert _SPEC is not None
    _STARTED.put(chunk_id)
    return [fly(_SPEC, e) for e in chunk]


def _died_row(spec: CampaignSpec, episode: Episode, attempts: int, why: str = "") -> dict[str, Any]:
    from landsim.campaign.episode import _blank

    row = _blank(spec, episode)
    row.update(outcome="error", flown=True, run_attempts=attempts, margin=-math.inf,
               reason=why or f"the worker process died {attempts} times flying this episode (killed, out of memory "
                             "or a crash in native code); it is reproduced by the case file's command")
    return row


class LocalBackend:
    """A pool of ``workers`` spawned processes on this machine."""

    name = "local"

    def __init__(self, workers: int | None = None):
        self.workers = workers or os.cpu_count() or 1
        self._pool: ProcessPoolExecutor | None = None
        self._pool_key: tuple | None = None
        self._started = None

    def _pool_for(self, spec: CampaignSpec, workers: int) -> tuple[ProcessPoolExecutor, Any]:
        """The open pool if it serves ``spec`` with ``workers`` processes, else a new one
        (so that a caller flying batch after batch, as the failure search does, starts the workers once)."""
        if self._pool is not None and self._pool_key[0] is spec and self._pool_key[1] == workers:
            return self._pool, self._started
        self.close()
        ctx = multiprocessing.get_context("spawn")
        self._started = ctx.SimpleQueue()
        self._pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker,
                                         initargs=(spec, os.getpid(), self._started))
        self._pool_key = (spec, workers)
        return self._pool, self._started

    def _drive(self, spec: CampaignSpec, chunks: list[list[Episode]], workers: int, attempts: dict[int, int]):
        """Fly ``chunks`` in the pool; yields rows (stamped with their
        attempt); returns the chunks lost to a broken pool, each with whether a
        worker had begun it (the broken pool is then closed)."""
        pool, started_q = self._pool_for(spec, workers)
        futures = {pool.submit(_fly_chunk, cid, c): (cid, c) for cid, c in enumerate(chunks)}
        lost = []
        while futures:
            done, _ = wait(futures, return_when=FIRST_COMPLETED)
            for f in done:
                cid, chunk = futures.pop(f)
                try:
                    rows = f.result()
                except BrokenProcessPool:
                    lost.append((cid, chunk))
                    continue
                for r in rows:
                    r["run_attempts"] = attempts.get(r["index"], 0) + 1
                    yield r
        if not lost:
            return []
        started = set()
        while not started_q.empty():
            started.add(started_q.get())
        self.close()
        return [(chunk, cid in started) for cid, chunk in lost]

    def run(self, spec: CampaignSpec, episodes: list[Episode]) -> Iterator[dict[str, Any]]:
        attempts: dict[int, int] = {}
        queue = _chunks(episodes, chunk_size(len(episodes), self.workers, spec.loop))
        suspects: list[Episode] = []
        idle_breaks = 0
        try:
            while queue or suspects:
                if suspects:  # alone, in a pool of its own: a death is then its own
                    batch, workers = [[suspects.pop(0)]], 1
                else:
                    batch, queue, workers = queue, [], self.workers
                lost = yield from self._drive(spec, batch, workers, attempts)
                flown = sum(len(c) for c in batch) - sum(len(c) for c, _ in lost)
                for chunk, began in lost:
                    if not began:  # never reached a worker: no strike
                        queue.append(chunk)
                        continue
                    for ep in chunk:
                        attempts[ep.index] = attempts.get(ep.index, 0) + 1
                        if attempts[ep.index] >= MAX_ATTEMPTS:
                            yield _died_row(spec, ep, attempts[ep.index])
                        else:
                            suspects.append(ep)
                idle_breaks = idle_breaks + 1 if lost and flown == 0 and not any(b for _, b in lost) else 0
                if idle_breaks >= MAX_ATTEMPTS:
                    raise RuntimeError(
                        "the campaign's worker processes die before flying anything. A script that runs a campaign "
                        "must start it under `if __name__ == \"__main__\":` (spawned workers import the main module "
                        "again); otherwise run one episode with `python -m landsim run` to see why")
                suspects.sort(key=lambda ep: ep.index)
        except BaseException:
            self.close()
            raise
        if self._pool_key is not None and self._pool_key[1] != self.workers:
            self.close()  # the last pool was a single suspect's

    def close(self) -> None:
        """Stop the pool and its workers now (at the end, on Ctrl-C, SIGTERM or an error in the driver)."""
        pool, self._pool, self._pool_key = self._pool, None, None
        started, self._started = self._started, None
        if started is not None:
            started.close()
        if pool is None:
            return
        # ProcessPoolExecutor has no terminate(); its worker table is the way to stop running episodes now
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)


# ------------------------------------------------------------------------- Ray
def _ray_fly_chunk(spec: CampaignSpec, chunk: list[Episode]) -> list[dict[str, Any]]:
    return [fly(spec, e) for e in chunk]


class RayBackend:
    """Ray tasks: on a local Ray instance with ``workers`` CPUs, or on the
    cluster at ``address`` (``"auto"``, ``"ray://host:10001"``, ...), where
    every node needs landsim installed (and the controller file, if any, at
    the same path: or ship it with Ray's ``runtime_env``)."""

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None):
        try:
            import ray
        except ImportError:
            raise RuntimeError("--backend ray needs Ray: pip install 'landsim[cluster]' (or pip install ray)") from None
        self._ray = ray
        self.address = address
        self.workers = workers
        self._started = False

    def run(self, spec: CampaignSpec, episodes: list[Episode]) -> Iterator[dict[str, Any]]:
        ray = self._ray
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if self.address:
                kwargs["address"] = self.address
            else:
                kwargs["num_cpus"] = self.workers or os.cpu_count() or 1
            ray.init(**kwargs)
            self._started = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.workers = self.workers or cpus
        task = ray.remote(num_cpus=1, max_retries=MAX_ATTEMPTS - 1)(_ray_fly_chunk)
        spec_ref = ray.put(spec)
        refs = {task.remote(spec_ref, c): c for c in _chunks(episodes, chunk_size(len(episodes), cpus, spec.loop))}
        try:
            while refs:
                done, _ = ray.wait(list(refs), num_returns=1)
                for ref in done:
                    chunk = refs.pop(ref)
                    try:
                        rows = ray.get(ref)
                    except ray.exceptions.RayError as exc:
                        # fly() turns an episode's own exceptions into rows: this is Ray's (a worker that died
                        # MAX_ATTEMPTS times, a node lost, landsim missing on a node)
                        why = f"Ray could not fly this episode: {type(exc).__name__}: {str(exc).strip()[:500]}"
                        rows = [_died_row(spec, ep, MAX_ATTEMPTS, why) for ep in chunk]
                    yield from rows
        finally:
            for ref in refs:  # only when the driver stops early
                ray.cancel(ref, force=True)

    def close(self) -> None:
        """Shut down the Ray instance this backend started (not a cluster it joined)."""
        if self._started:
            self._ray.shutdown()
            self._started = False


def make_backend(name: str, *, workers: int | None = None, address: str | None = None):
    """The backend ``name`` (``local`` or ``ray``)."""
    if name == "local":
        if address:
            raise ValueError("--address is for --backend ray")
        return LocalBackend(workers)
    if name == "ray":
        return RayBackend(workers, address)
    raise ValueError(f"--backend {name!r}: use one of {', '.join(BACKENDS)}")
