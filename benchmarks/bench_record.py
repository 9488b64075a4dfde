"""Cost of a Rerun recording: a rendered run with and without recording.

Flies the rendered ``nominal`` episode (camera="render", baseline autopilot)
in one process, alternately without and with a :class:`landsim.io.recorder.Recorder`
(``--rounds`` times each; the first, unrecorded, warms up the renderer and is
not counted), and prints the median wall time of each, their ratio, the time
spent inside the recorder's calls (log_reset/log_step/close), what was logged
and the file size. Goal: recording adds at most 20 % to a rendered run.

    python benchmarks/bench_record.py [--rounds 3] [--scenario nominal] [--jpeg-quality 85]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from landsim.controllers import load_controller
from landsim.io.recorder import Recorder
from landsim.io.report import summarise
from landsim.scenario import load_scenario
from landsim.sim import Simulation


def fly(sim: Simulation, ctl, recorder: Recorder | None) -> tuple[float, float, float]:
    """One episode; returns (wall time, CPU time of this process, wall time inside the recorder's calls)."""
    in_rec = 0.0
    t0, c0 = time.perf_counter(), time.process_time()
    r = sim.reset()
    if recorder is not None:
        t = time.perf_counter()
        recorder.log_reset(r)
        in_rec += time.perf_counter() - t
    ctl.reset(sim.scenario)
    while not r.done:
        c = ctl.act(r.nav)
        r = sim.step(c)
        if recorder is not None:
            t = time.perf_counter()
            recorder.log_step(r, c)
            in_rec += time.perf_counter() - t
    if recorder is not None:
        t = time.perf_counter()
        recorder.close(summarise(sim, controller="baseline"))
        in_rec += time.perf_counter() - t
    return time.perf_counter() - t0, time.process_time() - c0, in_rec


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3, help="runs of each kind (default 3)")
    ap.add_argument("--scenario", default="nominal")
    ap.add_argument("--jpeg-quality", type=int, default=85)
    args = ap.parse_args()
    if args.rounds < 1:
        ap.error("--rounds must be >= 1")
    sc = load_scenario(args.scenario)
    sim = Simulation(sc, seed=0, camera="render")
    ctl = load_controller("baseline")
    fly(sim, ctl, None)  # warm-up: renderer, texture upload, caches
    plain, recorded = [], []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.rrd"
        for _ in range(args.rounds):  # alternate, so that drift in the machine's load hits both alike
            plain.append(fly(sim, ctl, None))
            rec = Recorder(path, scenario=sc, jpeg_quality=args.jpeg_quality)
            recorded.append(fly(sim, ctl, rec))
        size_mb = path.stat().st_size / 1e6
    sim.close()
    med = statistics.median
    wall_ratio = med(r[0] / p[0] for p, r in zip(plain, recorded))
    cpu_ratio = med(r[1] / p[1] for p, r in zip(plain, recorded))
    t_plain, t_in = med(p[0] for p in plain), med(r[2] for r in recorded)
    print(f"scenario {sc.name}, camera=render, {args.rounds} alternating rounds (medians)")
    print(f"  wall time without recording: {t_plain:6.2f} s  ({', '.join(f'{p[0]:.2f}' for p in plain)})")
    print(f"  wall time with recording:    {med(r[0] for r in recorded):6.2f} s  "
          f"({', '.join(f'{r[0]:.2f}' for r in recorded)})")
    print(f"  wall-time ratio with/without, per round: {wall_ratio:.3f}  "
          f"(recording costs {100 * (wall_ratio - 1):+.1f} %; goal <= +20 %)")
    print(f"  CPU-time ratio (this process, all threads): {cpu_ratio:.3f}")
    print(f"  main thread inside the recorder's calls: {t_in:.2f} s = {100 * t_in / t_plain:.1f} % of a plain run")
    print(f"  logged: {rec.n_steps} steps, {rec.n_frames} camera frames, {rec.n_images} images "
          f"(JPEG q{args.jpeg_quality}); file {size_mb:.1f} MB")


if __name__ == "__main__":
    main()
