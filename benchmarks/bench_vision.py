"""Wall time of the vision chain for one 1292 x 964 frame, single core.

Renders a few frames (the ``paper`` target on the bench, the ``landing``
target on the default approach), then times, per frame, the median over
``--repeats`` calls of

* grey: RGB -> grey (``cv2.cvtColor``);
* segment: grey levels, threshold, contours and their moments;
* decode: disc candidates, local model, homography, bits, validation,
  sub-pixel centres (= ``detect_markers`` minus the two above);
* solve: ``solve_detections`` (refined solve, two rounds of the
  ellipse-centre correction, outlier check, RAC);
* total: ``measure_pose`` (all of the above);
* total CPU: the same, in CPU time of the thread (``time.thread_time``):
  on a machine shared with other jobs the wall times include the time
  the CPU was given to them, the CPU time does not.

All medians over the repeats. OpenMP / BLAS / OpenCV threads are set to 1
and, after rendering, the process is pinned to one CPU. Goal: total <= 5 ms.

    python benchmarks/bench_vision.py [--repeats 30]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2  # noqa: E402

from landsim.sensing.render import Renderer  # noqa: E402
from landsim.sensing.views import approach_view  # noqa: E402
from landsim.io.reproduce import BenchCase, bench_pose  # noqa: E402
from landsim.target import load_target  # noqa: E402
from landsim.vision import decode, pose  # noqa: E402
from landsim.vision import segment as seg  # noqa: E402

cv2.setNumThreads(1)


def approach_frame(target, slant_m: float):
    view = approach_view(target, slant_m)
    return view.pose, view.intrinsics


def frames():
    paper, landing = load_target("paper"), load_target("landing")
    out = []
    with Renderer(target=paper, width_px=1292, height_px=964, runway=None) as r:
        for label, case in (
            ("paper 25 mm, pitch -25", BenchCase("bench", 25.0, 0.0, -25.0, 0.0)),
            ("paper 12 mm, pitch -40 roll 15", BenchCase("bench", 12.0, 10.0, -40.0, 15.0)),
        ):
            pose, intr, _, _ = bench_pose(paper, case)
            out.append((label, paper, intr, r.render_pose(pose=pose, intrinsics=intr)))
    with Renderer(target=landing, width_px=1292, height_px=964) as r:
        for slant in (150.0, 80.0, 30.0):
            pose, intr = approach_frame(landing, slant)
            out.append((f"landing {slant:.0f} m", landing, intr, r.render_pose(pose=pose, intrinsics=intr)))
    return out


def median_ms(fn, repeats: int, clock=time.perf_counter) -> float:
    fn()  # warm up
    times = []
    for _ in range(repeats):
        t0 = clock()
        fn()
        times.append(clock() - t0)
    return 1e3 * float(np.median(times))


def segment(grey):
    """Grey levels and segmentation, into the binary image buffer as ``detect_markers`` does."""
    return seg.make_frame(grey, *seg.grey_levels(grey), out=seg.frame_buffer("binary", grey.shape))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=30, help="timed calls per frame and part")
    args = ap.parse_args()
    print(f"numpy {np.__version__}, opencv {cv2.__version__}, single-threaded; median of {args.repeats} calls [ms]")
    print(f"{'frame':<32} {'markers':>7} {'grey':>6} {'segment':>8} {'decode':>7} {'solve':>6} {'total':>6} {'total CPU':>9}")
    rendered = frames()  # (llvmpipe renders on all cores)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[-1]})  # then time on one core
    totals, cpu_totals = [], []
    for label, target, intr, image in rendered:
        pp = (intr.cx_px, intr.cy_px)
        dets = decode.detect_markers(image, target)
        grey = seg.to_grey(image)
        t_grey = median_ms(lambda: seg.to_grey(image), args.repeats)
        t_seg = median_ms(lambda: segment(grey), args.repeats)
        t_detect = median_ms(lambda: decode.detect_markers(image, target), args.repeats)
        t_solve = median_ms(lambda: pose.solve_detections(dets, target, pp), args.repeats)
        t_total = median_ms(lambda: pose.measure_pose(image, target, pp), args.repeats)
        t_cpu = median_ms(lambda: pose.measure_pose(image, target, pp), args.repeats, clock=time.thread_time)
        totals.append(t_total)
        cpu_totals.append(t_cpu)
        print(f"{label:<32} {len(dets):>7d} {t_grey:>6.2f} {t_seg:>8.2f} {t_detect - t_grey - t_seg:>7.2f} "
              f"{t_solve:>6.2f} {t_total:>6.2f} {t_cpu:>9.2f}")
    print(f"median total over the frames: {np.median(totals):.2f} ms, CPU {np.median(cpu_totals):.2f} ms (goal <= 5 ms)")


if __name__ == "__main__":
    main()
