"""Campaign throughput: episodes per second of one truth-loop campaign on the
local process pool (1 and 2 workers) and on a local Ray instance (2 workers).

The campaign is the quick spec's envelope (``campaigns/quick.toml``: the
baseline on the truth, nominal and offset-start, wind and start offsets, Latin
hypercube) with ``--episodes`` episodes in all (half per scenario). Every
configuration flies it with ``run_campaign(..., report=False, progress=False)``
into a fresh temporary folder, and then flies a tiny campaign of the same kind
(2 episodes, one per scenario), also into a fresh folder. Ray is started by
the backend (``ray.init(num_cpus=2)``) and shut down after each run; ray is
imported once before the first measurement, so its import is not counted.

Prints, medians of ``--repeats`` rounds (the configurations alternate, their
order reversed every other round, so the machine's drift affects all alike):
  - per configuration: episodes, wall s (everything: pool or Ray start-up,
    flying, storing, shutting down), episodes/s from that wall time, the
    steady rate and the start-up cost, the mean time of one episode inside
    its worker (the rows' ``run_wall_s``: contention for the cores shows
    here), the driver process's own CPU seconds, its descendants' CPU
    seconds (the workers; Ray's raylet, GCS, ...) and the cores used, i.e.
    all that CPU over the wall time (a busy machine shows here: on 2 cores
    a 2-worker run that uses ~1 core cannot be twice as fast);
  - the ratio 2 workers / 1 worker (local pool; goal >= 1.8), Ray 2 / local 2,
    Ray's overhead per episode in ms and its start-up cost, and the CPU count;
  - "identical results: yes/no": every result table (all configurations, all
    rounds) equal to the first once the ``run_`` columns are dropped (rows
    sorted by index, column by column, NaN equal to NaN). Exit status 1 if not.

Steady rate and start-up, from the two campaign sizes: wall(n) = start-up +
n / rate, so rate = (N - 2) / (wall(N) - wall(2)) and start-up =
wall(2) - 2 / rate (pool or Ray start, the workers' imports, first-episode
warm-up and shutdown: the cost paid once per campaign).

    python benchmarks/bench_campaign.py [--episodes 300] [--repeats 2]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa

from landsim.campaign.run import run_campaign
from landsim.campaign.spec import CampaignSpec, spec_from_dict

CONFIGS = (("local", 1), ("local", 2), ("ray", 2))
TINY = 2  # episodes of the start-up measurement (one per scenario)


def make_spec(episodes: int) -> CampaignSpec:
    """The quick spec's envelope with about ``episodes`` episodes in all (2 scenarios)."""
    data = {
        "name": "bench-campaign",
        "description": "benchmarks/bench_campaign.py: the quick campaign's envelope",
        "seed": 1,
        "episodes": max(1, episodes // 2),
        "scenarios": {"names": ["nominal", "offset-start"]},
        "envelope": {
            "wind.headwind_mps": [-2.0, 6.0],
            "wind.crosswind_mps": [-4.0, 4.0],
            "approach.height_offset_m": [-5.0, 5.0],
        },
        "sampling": {"method": "lhs"},
        "run": {"loop": "truth", "controller": "baseline"},
    }
    return spec_from_dict(data, name="bench-campaign")


@dataclass
class Measurement:
    wall_s: float
    episode_s: float  # mean run_wall_s of the rows
    driver_cpu_s: float  # user + sys of this process during the run
    children_cpu_s: float  # user + sys of the descendant processes (the workers; Ray's raylet, GCS, ...)
    table: pa.Table  # without the run_ columns, sorted by index


def _cpu(who: int) -> float:
    r = resource.getrusage(who)
    return r.ru_utime + r.ru_stime


class DescendantCPU:
    """CPU seconds of this process's descendants, sampled from /proc every
    ``period`` s (Linux): the last value seen of each process, summed. Ray's
    workers are children of its raylet, not of this process, and are never
    reaped by it, so ``RUSAGE_CHILDREN`` misses them; a sample misses at most
    the last ``period`` s of each process."""

    def __init__(self, period: float = 0.25):
        self.period = period
        self.seen: dict[tuple[int, int], float] = {}  # (pid, start time) -> CPU s
        self._stop = threading.Event()
        self._tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
        self._thread = threading.Thread(target=self._loop, daemon=True, name="bench-cpu-sampler")

    def _sample(self) -> None:
        procs = {}
        for d in os.listdir("/proc"):
            if not d.isdigit():
                continue
            try:
                with open(f"/proc/{d}/stat", "rb") as f:
                    fields = f.read().rsplit(b")", 1)[1].split()
            except OSError:
                continue
            # after the name: state ppid ... utime (12th) stime (13th) ... starttime (20th)
            procs[int(d)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / self._tick, int(fields[19]))
        mine = {os.getpid()}
        changed = True
        while changed:
            changed = False
            for pid, (ppid, _, _) in procs.items():
                if ppid in mine and pid not in mine:
                    mine.add(pid)
                    changed = True
        for pid in mine - {os.getpid()}:
            _, cpu, start = procs[pid]
            self.seen[(pid, start)] = max(cpu, self.seen.get((pid, start), 0.0))

    def _loop(self) -> None:
        while not self._stop.wait(self.period):
            self._sample()

    def __enter__(self) -> DescendantCPU:
        if os.path.isdir("/proc"):
            self._sample()
            self.before = dict(self.seen)
            self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()

    @property
    def cpu_s(self) -> float:
        """CPU seconds used since ``__enter__`` by the descendants seen."""
        return sum(v - self.before.get(k, 0.0) for k, v in self.seen.items())


def fly(spec: CampaignSpec, backend: str, workers: int) -> Measurement:
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmp:
        cpu0, child0 = _cpu(resource.RUSAGE_SELF), _cpu(resource.RUSAGE_CHILDREN)
        with DescendantCPU() as sampled:
            t0 = time.perf_counter()
            run = run_campaign(spec, Path(tmp) / "out", workers=workers, backend=backend, progress=False, report=False)
            wall = time.perf_counter() - t0
        cpu, reaped = _cpu(resource.RUSAGE_SELF) - cpu0, _cpu(resource.RUSAGE_CHILDREN) - child0
        child = max(reaped, sampled.cpu_s)  # reaped children are exact (the local pool's workers)
    table = run.table.sort_by("index")
    if table.num_rows != spec.episode_count():
        raise RuntimeError(f"{backend} x{workers}: {table.num_rows} rows for {spec.episode_count()} episodes")
    episode_s = float(np.mean(table.column("run_wall_s").to_numpy()))
    kept = table.select([c for c in table.column_names if not c.startswith("run_")])
    return Measurement(wall, episode_s, cpu, child, kept)


def table_difference(a: pa.Table, b: pa.Table) -> str | None:
    """None if ``a`` and ``b`` hold the same values (NaN equal to NaN), else what differs."""
    if a.column_names != b.column_names:
        return f"columns differ: {sorted(set(a.column_names) ^ set(b.column_names))}"
    if a.num_rows != b.num_rows:
        return f"{a.num_rows} rows against {b.num_rows}"
    for name in a.column_names:
        ca, cb = a.column(name).combine_chunks(), b.column(name).combine_chunks()
        if ca.type != cb.type:
            return f"column {name}: type {ca.type} against {cb.type}"
        if pa.types.is_floating(ca.type):
            na, nb = ca.is_null().to_numpy(zero_copy_only=False), cb.is_null().to_numpy(zero_copy_only=False)
            va, vb = ca.to_numpy(zero_copy_only=False), cb.to_numpy(zero_copy_only=False)
            same = (na == nb) & (na | (va == vb) | (np.isnan(va) & np.isnan(vb)))
        else:
            if ca.equals(cb):
                continue
            same = np.array([x == y for x, y in zip(ca.to_pylist(), cb.to_pylist())])
        if not same.all():
            i = int(np.flatnonzero(~same)[0])
            return (f"column {name}: {int((~same).sum())} rows differ, first at index "
                    f"{a.column('index')[i].as_py()}: {ca[i].as_py()!r} against {cb[i].as_py()!r}")
    return None


def label(backend: str, workers: int) -> str:
    return f"{backend} x{workers}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=300,
                    help="episodes of the measured campaign, in all (even: half per scenario); "
                         "~0.1 s each, so 300 is ~30 s with 1 worker")
    ap.add_argument("--repeats", type=int, default=2, help="rounds of all configurations (medians are taken)")
    args = ap.parse_args()
    if args.episodes < 2 * TINY or args.repeats < 1:
        ap.error(f"--episodes must be at least {2 * TINY} and --repeats at least 1")

    import ray  # noqa: F401  (imported once here: the import is not counted in Ray's first run)

    spec, tiny = make_spec(args.episodes), make_spec(TINY)
    n, n_tiny = spec.episode_count(), tiny.episode_count()
    cpus = os.cpu_count()
    affinity = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else cpus
    print(f"campaign: truth loop, baseline, {n} episodes (tiny: {n_tiny}); {args.repeats} rounds; "
          f"CPUs: {cpus} (usable by this process: {affinity})", flush=True)

    load0 = os.getloadavg()
    full: dict[tuple, list[Measurement]] = {c: [] for c in CONFIGS}
    small: dict[tuple, list[Measurement]] = {c: [] for c in CONFIGS}
    for r in range(args.repeats):
        order = CONFIGS if r % 2 == 0 else CONFIGS[::-1]
        for c in order:
            full[c].append(fly(spec, *c))
            small[c].append(fly(tiny, *c))
            print(f"  round {r + 1}: {label(*c):<9} {full[c][-1].wall_s:7.2f} s ({n} ep), "
                  f"{small[c][-1].wall_s:6.2f} s ({n_tiny} ep)", flush=True)

    med = statistics.median
    stats = {}
    for c in CONFIGS:
        wall, wall_tiny = med(m.wall_s for m in full[c]), med(m.wall_s for m in small[c])
        rate = (n - n_tiny) / (wall - wall_tiny) if wall > wall_tiny else float("nan")
        startup = wall_tiny - n_tiny / rate
        stats[c] = {"wall": wall, "eps": n / wall, "rate": rate, "startup": startup,
                    "episode": med(m.episode_s for m in full[c]), "cpu": med(m.driver_cpu_s for m in full[c]),
                    "child": med(m.children_cpu_s for m in full[c]),
                    "cores": med((m.driver_cpu_s + m.children_cpu_s) / m.wall_s for m in full[c])}

    print()
    print(f"{'configuration':<14} {'episodes':>8} {'wall s':>8} {'ep/s':>7} {'steady ep/s':>12} {'start-up s':>11} "
          f"{'episode s':>10} {'driver CPU s':>13} {'child CPU s':>12} {'cores used':>11}")
    for c in CONFIGS:
        s = stats[c]
        print(f"{label(*c):<14} {n:8d} {s['wall']:8.2f} {s['eps']:7.2f} {s['rate']:12.2f} {s['startup']:11.2f} "
              f"{s['episode']:10.4f} {s['cpu']:13.2f} {s['child']:12.2f} {s['cores']:11.2f}")
    print(f"  ep/s: from the whole wall time; steady ep/s and start-up: the fit wall(n) = start-up + n / rate over "
          f"{n} and {n_tiny} episodes;\n  episode s: mean run_wall_s of a row (wall time inside the worker: it grows "
          "when the workers do not get a core each);\n  driver CPU s: this process (its sampling thread included); child CPU s: its descendant "
          "processes\n  (workers, and Ray's raylet, GCS, ...: reaped children's exact CPU, or /proc sampled every "
          "0.25 s, the larger);\n  cores used: (driver + child CPU) "
          "/ wall. Load average before / after: "
          f"{' '.join(f'{x:.2f}' for x in load0)} / {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print()
    l1, l2, r2 = stats[("local", 1)], stats[("local", 2)], stats[("ray", 2)]
    print(f"local 2 workers / 1 worker      : {l2['eps'] / l1['eps']:6.3f} (wall incl. start-up), "
          f"{l2['rate'] / l1['rate']:6.3f} (steady)   (goal >= 1.8)")
    print(f"ray 2 workers / local 2 workers : {r2['eps'] / l2['eps']:6.3f} (wall incl. start-up), "
          f"{r2['rate'] / l2['rate']:6.3f} (steady)")
    print(f"ray overhead per episode        : {1000 * (r2['wall'] - l2['wall']) / n:6.2f} ms (wall incl. start-up), "
          f"{1000 * (1 / r2['rate'] - 1 / l2['rate']):6.2f} ms (steady)")
    print(f"start-up cost                   : ray {r2['startup']:.2f} s, local x2 {l2['startup']:.2f} s, "
          f"local x1 {l1['startup']:.2f} s (ray - local x2: {r2['startup'] - l2['startup']:+.2f} s)")
    print(f"CPU count                       : {cpus} (usable: {affinity})")

    problems = []
    for runs, what in ((full, f"{n} episodes"), (small, f"{n_tiny} episodes")):
        ref = runs[CONFIGS[0]][0].table
        for c in CONFIGS:
            for i, m in enumerate(runs[c]):
                diff = table_difference(ref, m.table)
                if diff:
                    problems.append(f"{label(*c)} round {i + 1} ({what}): {diff}")
    print(f"identical results: {'no' if problems else 'yes'}")
    for p in problems:
        print(f"  {p}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
