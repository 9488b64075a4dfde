"""Robustness of the marker detector on many rendered frames: wrong IDs, misses, time.

Renders random bench poses of the ``paper`` target and approach frames of the
``landing`` target, each clean and with six sets of image effects (read
noise 3-25 DN, gain 0.45 and 1.4, motion blur from 4-20 ms exposures at a
random camera rate), runs :func:`landsim.vision.decode.detect_markers` on
every frame and checks each decoded marker against the true projection of
its centre. Prints, per target and overall: frames, markers decoded, wrong
IDs (a decoded centre more than 20 px from the claimed marker's true
projection; a wrong ID lands a marker spacing away), the largest centre
error of the rest (uncorrected ellipse centres, so up to a few px at 15 m),
and the mean detection time per frame. Run it after any change to the
detector: the wrong-ID count must stay 0.

    python benchmarks/stress_detect.py [--bench 60] [--approach 40] [--seed 123]

With the defaults (700 frames) it takes about a minute on 2 cores.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_vision import approach_frame  # noqa: E402
from landsim.sensing import camera as cam  # noqa: E402
from landsim.sensing.render import Renderer  # noqa: E402
from landsim.io.reproduce import BenchCase, bench_pose  # noqa: E402
from landsim.target import load_target  # noqa: E402
from landsim.vision import detect_markers  # noqa: E402

EFFECTS = (
    None,
    cam.ImageEffectsConfig(read_noise_std_dn=8.0),
    cam.ImageEffectsConfig(gain=0.45, read_noise_std_dn=4.0),
    cam.ImageEffectsConfig(gain=1.4, read_noise_std_dn=3.0),
    cam.ImageEffectsConfig(read_noise_std_dn=3.0, exposure_s=0.004),
    cam.ImageEffectsConfig(read_noise_std_dn=15.0, exposure_s=0.01),
    cam.ImageEffectsConfig(read_noise_std_dn=25.0, exposure_s=0.02),
)
WRONG_ID_PX = 20.0


def _poses(target_name: str, target, n: int, rng: np.random.Generator):
    for _ in range(n):
        if target_name == "paper":
            case = BenchCase("stress", float(rng.choice([12.0, 16.0, 25.0, 35.0])), float(rng.uniform(-20, 20)),
                             float(rng.uniform(-45, -12)), float(rng.uniform(-20, 20)))
            pose, intr, _, _ = bench_pose(target, case, frame_share=float(rng.uniform(0.4, 1.0)))
        else:
            pose, intr = approach_frame(target, float(rng.uniform(15.0, 200.0)))
        yield pose, intr


def run(target_name: str, n_poses: int, rng: np.random.Generator) -> dict:
    target = load_target(target_name)
    stats = {"frames": 0, "markers": 0, "wrong_ids": 0, "max_centre_error_px": 0.0, "detect_s": 0.0}
    kwargs = {"runway": None} if target_name == "paper" else {}  # the bench has no runway around the board
    with Renderer(target=target, width_px=1292, height_px=964, **kwargs) as renderer:
        for pose, intr in _poses(target_name, target, n_poses, rng):
            clean = renderer.render_pose(pose=pose, intrinsics=intr)
            truth = dict(zip(target.marker_ids, cam.project_points(target.marker_centres_W_m, pose=pose, intrinsics=intr)))
            for effects in EFFECTS:
                image = clean if effects is None else cam.apply_image_effects(
                    clean, config=effects, rng=rng, angular_rate_C_radps=rng.normal(0.0, 0.2, 3), intrinsics=intr)
                t0 = time.perf_counter()
                dets = detect_markers(image, target)
                stats["detect_s"] += time.perf_counter() - t0
                stats["frames"] += 1
                stats["markers"] += len(dets)
                for d in dets:
                    err = float(np.linalg.norm(d.uv_px - truth[d.marker_id]))
                    if err > WRONG_ID_PX:
                        stats["wrong_ids"] += 1
                    else:
                        stats["max_centre_error_px"] = max(stats["max_centre_error_px"], err)
    return stats


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench", type=int, default=60, help="random bench poses of the paper target (x7 frames)")
    ap.add_argument("--approach", type=int, default=40, help="approach poses of the landing target (x7 frames)")
    ap.add_argument("--seed", type=int, default=123)
    args = ap.parse_args()
    if args.bench < 0 or args.approach < 0:
        ap.error("--bench and --approach must be >= 0")
    rng = np.random.default_rng(args.seed)
    total = {"frames": 0, "markers": 0, "wrong_ids": 0}
    print(f"{'target':<8} {'frames':>6} {'markers':>8} {'wrong IDs':>9} {'max centre err px':>18} {'ms/frame':>9}")
    for name, n in (("paper", args.bench), ("landing", args.approach)):
        if n == 0:
            continue
        s = run(name, n, rng)
        print(f"{name:<8} {s['frames']:>6} {s['markers']:>8} {s['wrong_ids']:>9} {s['max_centre_error_px']:>18.3f} "
              f"{1e3 * s['detect_s'] / s['frames']:>9.2f}")
        for k in total:
            total[k] += s[k]
    print(f"{'all':<8} {total['frames']:>6} {total['markers']:>8} {total['wrong_ids']:>9}")
    return 1 if total["wrong_ids"] else 0


if __name__ == "__main__":
    sys.exit(main())
