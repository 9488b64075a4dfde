"""The campaign driver: what is still to fly, the backend that flies it, the
store that keeps each row as it arrives, the progress bar, and the report at
the end."""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa

from landsim.campaign.backends import make_backend
from landsim.campaign.spec import CampaignSpec
from landsim.campaign.store import ResultStore

__all__ = ["CampaignRun", "run_campaign"]

#: Seconds between two progress lines when stderr is not a terminal.
LOG_EVERY_S = 30.0


def _log_progress(name: str, done: int, total: int, flown: int, elapsed_s: float) -> None:
    rate = flown / elapsed_s if elapsed_s > 0 else 0.0
    eta = (total - done) / rate if rate > 0 else float("inf")
    print(f"campaign {name}: {done}/{total} episodes, {rate:.2f} episodes/s, ETA {eta / 60:.1f} min",
          file=sys.stderr, flush=True)


@dataclass
class CampaignRun:
    """What a call of :func:`run_campaign` did."""

    out: Path
    table: pa.Table  #: every row of the campaign (this call's and earlier ones')
    flown_now: int  #: episodes flown by this call
    skipped: int  #: episodes already on disk (``resume``)
    wall_s: float
    backend: str
    workers: int


def run_campaign(spec: CampaignSpec, out: str | os.PathLike, *, workers: int | None = None, backend: str = "local",
                 address: str | None = None, resume: bool = False, progress: bool = True,
                 report: bool = True) -> CampaignRun:
    """Fly every episode of ``spec`` not yet in ``out`` and write the results
    (and, with ``report``, ``report.md``, its plots and ``summary.json``).

    Interrupted (Ctrl-C, SIGTERM, an error), the rows that arrived are on
    disk; ``resume=True`` on the same folder flies the rest.

    Raises:
        CampaignExistsError: ``out`` holds another campaign, or this one without ``resume``.
        ValueError: a bad backend or worker count.
        RuntimeError: Ray is missing for ``backend="ray"``; the workers cannot start.
    """
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"--workers {workers!r}: give a positive number of worker processes")
    t0 = time.perf_counter()
    engine = make_backend(backend, workers=workers, address=address)
    store = ResultStore(out, spec, resume=resume)
    done = store.done()
    todo = [e for e in spec.episodes() if e.index not in done]
    from tqdm import tqdm

    total = len(todo) + len(done)
    bar = tqdm(total=total, initial=len(done), unit="ep", desc=spec.name, disable=not progress or None,
               smoothing=0.05, dynamic_ncols=True)
    # without a terminal (a log file, CI) tqdm stays silent: a plain line every LOG_EVERY_S instead
    log = progress and bar.disable
    next_log = time.perf_counter() + LOG_EVERY_S
    flown = 0
    try:
        if todo:
            for row in engine.run(spec, todo):
                store.add(row)
                flown += 1
                bar.update(1)
                if log and time.perf_counter() >= next_log:
                    next_log += LOG_EVERY_S
                    _log_progress(spec.name, len(done) + flown, total, flown, time.perf_counter() - t0)
    finally:
        engine.close()
        bar.close()
        store.flush()
    workers_used = getattr(engine, "workers", 0) or 0
    table = store.finish(run={"wall_s": time.perf_counter() - t0, "backend": engine.name, "workers": workers_used,
                              "flown_now": flown, "skipped": len(done)})
    result = CampaignRun(out=Path(out), table=table, flown_now=flown, skipped=len(done),
                         wall_s=time.perf_counter() - t0, backend=engine.name, workers=workers_used)
    if report:
        from landsim.campaign.report import write_report

        write_report(spec, Path(out), table, run=result)
    return result
