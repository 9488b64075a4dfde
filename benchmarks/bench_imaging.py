"""Cost of the image formation chain (landsim.sensing.imaging) next to the render.

Renders the landing target at 1292 x 964 from the default approach (100 m
slant range, auto-zoom focal length, with the depth buffer), then times, in
alternating rounds in one process (the machine may be shared):

* render: ``Renderer.render_pose(..., return_depth=True)``;
* the chain with every source of ``IMAGING_REALISTIC`` on ("all"), with 2
  worker threads (the default) and 1; with the zoom moving (a new K every
  frame: the distortion's grid of nodes is recomputed); in dim light
  (1000 lx: an 8 ms exposure and a 14-sample motion blur);
* the all-on chain with one source off, for each source: the difference
  to "all" is what that source costs (the sensor model is always on: with
  it off the optical image is encoded back to sRGB instead, which costs
  more); the sensor, ISP and auto-exposure alone; JPEG alone;
* the stages of the all-on chain with 1 thread.

The camera moves as on the approach: 25 m/s along the 5 deg glide path and
body rates (0.05, -0.1, 0.08) rad/s; lens distortion (-0.08, 0.05, 5e-4,
-3e-4, 0) (chosen: a zoom lens' mid-range). Prints the median wall time of
each over the rounds, the median of the per-round ratios chain / render,
and the same in process CPU time (all threads: llvmpipe's and OpenCV's),
which the other jobs on a shared machine do not inflate. Goal: "all" <= 25 %
of the render.

    python benchmarks/bench_imaging.py [--rounds 25]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from landsim.sensing import camera as cam
from landsim.sensing import imaging as im
from landsim.sensing.render import Renderer
from landsim.sensing.views import approach_view
from landsim.target import load_target

DIST = (-0.08, 0.05, 5e-4, -3e-4, 0.0)
RATE_C_RADPS = np.array([0.05, -0.1, 0.08])


#: source -> the parameters that switch it off
SOURCES = {
    "haze": {"haze_visibility_km": float("inf")},
    "lighting field": {"lighting_field": False},
    "defocus": {"defocus_sigma_px": 0.0},
    "motion blur": {"motion_blur": False},
    "rolling shutter": {"rolling_shutter_line_s": 0.0},
    "distortion": {"distortion": False},
    "compression": {"compression": "none"},
}


def configs() -> dict[str, tuple[im.ImagingConfig, int]]:
    """name -> (config, worker threads)."""
    real = im.IMAGING_REALISTIC
    out = {
        "all": (real, 2),
        "all, 1 thread": (real, 1),
        "all, zoom moving": (real, 2),
        "all, 1000 lx": (dataclasses.replace(real, scene_white_lux=1000.0), 2),
    }
    out.update({f"all but {name}": (dataclasses.replace(real, **off), 2) for name, off in SOURCES.items()})
    alone = dataclasses.replace(real, **{k: v for off in SOURCES.values() for k, v in off.items()})
    out["sensor+ISP+AE alone (bayer)"] = (alone, 2)
    out["sensor+ISP+AE alone (mono)"] = (dataclasses.replace(alone, colour_filter="mono"), 2)
    out["jpeg 90 alone"] = (dataclasses.replace(im.IMAGING_IDEAL, compression="jpeg"), 2)
    return out


#: the chain's methods timed as its stages, and the JPEG round trip (a function of the module)
STAGES = ("_optics", "_sensor_maps", "_sampling_maps", "_sample_rows", "_expose", "_isp", "_jpeg_round_trip")


def stage_times(chain, call, render, frames: int) -> dict[str, float]:
    """Mean time [s] per frame in each stage of ``chain`` (1 thread), the
    frames interleaved with renders."""
    spent = dict.fromkeys(STAGES, 0.0)

    def timed(inner, name):
        def run(*args, **kwargs):
            t0 = time.perf_counter()
            out = inner(*args, **kwargs)
            spent[name] += time.perf_counter() - t0
            return out

        return run

    for name in STAGES[:-1]:
        setattr(chain, name, timed(getattr(chain, name), name))
    jpeg = im._jpeg_round_trip
    im._jpeg_round_trip = timed(jpeg, "_jpeg_round_trip")
    total = 0.0
    try:
        for _ in range(frames):
            render()
            t0 = time.perf_counter()
            call()
            total += time.perf_counter() - t0
    finally:
        im._jpeg_round_trip = jpeg
    out = {name: t / frames for name, t in spent.items()}
    out["_isp"] -= out["_jpeg_round_trip"]  # (the ISP's time without the JPEG it calls)
    out["total"] = total / frames
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=25, help="alternating rounds; medians are printed")
    args = parser.parse_args()
    target = load_target("landing")
    sensor = cam.sensor_preset("1292x964")
    view = approach_view(target, 100.0, sensor=sensor)
    glide = np.radians(5.0)
    vel_C_mps = view.pose.R_CW @ (25.0 * np.array([np.cos(glide), 0.0, np.sin(glide)]))
    renderer = Renderer(target=target, width_px=sensor.width_px, height_px=sensor.height_px)

    def render():
        return renderer.render_pose(pose=view.pose, intrinsics=view.intrinsics, return_depth=True)

    rgb, depth_m = render()
    K = view.intrinsics.K
    chains = {name: im.ImageChain(cfg, width_px=sensor.width_px, height_px=sensor.height_px,
                                  rng=np.random.default_rng(1), threads=threads)
              for name, (cfg, threads) in configs().items()}
    frame_rng = np.random.default_rng(2)
    zoom_step = [0]

    def chain_call(name):
        chain = chains[name]
        K_now = K
        if name == "all, zoom moving":  # the zoom moves 0.1 % a frame: a new K each time
            zoom_step[0] += 1
            K_now = K.copy()
            K_now[0, 0] *= 1.0 + 1e-3 * (zoom_step[0] % 50)
            K_now[1, 1] = K_now[0, 0]
        return chain.apply(rgb, depth_m=depth_m, K=K_now, dist=DIST, rate_C_radps=RATE_C_RADPS,
                           vel_C_mps=vel_C_mps, rng=frame_rng)

    cases = {"render": render, **{name: (lambda n=name: chain_call(n)) for name in chains}}
    for f in cases.values():  # warm-up: shaders, caches, auto-exposure settles
        for _ in range(3):
            f()
    wall = {name: [] for name in cases}
    cpu = {name: [] for name in cases}
    for _ in range(args.rounds):
        for name, f in cases.items():
            t0, c0 = time.perf_counter(), time.process_time()
            f()
            wall[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
    frames = {name: chain_call(name) for name in chains}
    single = chains["all, 1 thread"]
    stages = stage_times(single, lambda: single.apply(rgb, depth_m=depth_m, K=K, dist=DIST, rate_C_radps=RATE_C_RADPS,
                                                      vel_C_mps=vel_C_mps, rng=frame_rng), render, args.rounds)
    renderer.close()
    w_render, c_render = np.array(wall["render"]), np.array(cpu["render"])
    w_all, c_all = np.array(wall["all"]), np.array(cpu["all"])
    print(f"1292x964 landing target, 100 m approach, f = {view.intrinsics.fx_px:.0f} px; "
          f"median of {args.rounds} alternating rounds")
    print(f"{'':26s} {'wall ms':>8s} {'/render':>8s} {'CPU ms':>8s} {'/render':>8s} "
          f"{'exposure':>9s} {'gain':>5s} {'samples':>7s} {'streak px':>9s}")
    print(f"{'render':26s} {1e3 * np.median(w_render):8.1f} {'':8s} {1e3 * np.median(c_render):8.1f}")
    for name in chains:
        w, c = np.array(wall[name]), np.array(cpu[name])
        f = frames[name]
        print(f"{name:26s} {1e3 * np.median(w):8.1f} {100 * np.median(w / w_render):7.0f}% "
              f"{1e3 * np.median(c):8.1f} {100 * np.median(c / c_render):7.0f}% "
              f"{1e3 * f.exposure_s:7.3f}ms {f.gain:5.2f} {f.motion_samples:7d} {f.max_streak_px:9.2f}")
    print("\ncost of each source within the all-on chain (all - all but it, per-round medians):")
    for name in SOURCES:
        w, c = np.array(wall[f"all but {name}"]), np.array(cpu[f"all but {name}"])
        print(f"  {name:24s} {1e3 * np.median(w_all - w):6.1f} ms wall {100 * np.median((w_all - w) / w_render):5.0f}% "
              f"{1e3 * np.median(c_all - c):6.1f} ms CPU {100 * np.median((c_all - c) / c_render):5.0f}%")
    labels = {"_optics": "optics: sRGB->linear, haze, lighting, defocus",
              "_sensor_maps": "sampling maps on their nodes (distortion, flow)",
              "_sampling_maps": "sampling map upsampled to every pixel",
              "_sample_rows": "remap of the Bayer mosaic (stacked planes)",
              "_expose": "sensor: electrons, noise, ADC, tone table",
              "_isp": "ISP: demosaicing", "_jpeg_round_trip": "JPEG encode + decode"}
    print(f"\nstages of the all-on chain, 1 thread (mean over {args.rounds} frames, total {1e3 * stages['total']:.1f} ms):")
    for name in STAGES:
        print(f"  {labels[name]:50s} {1e3 * stages[name]:6.1f} ms")
    rest = stages["total"] - sum(stages[n] for n in STAGES)
    print(f"  {'rest (margins, metering, validation)':50s} {1e3 * rest:6.1f} ms")
    ratio = np.median(w_all / w_render)
    print(f"\nall sources on: chain / render = {100 * ratio:.0f} % of the render's wall time "
          f"(goal <= 25 %), {100 * np.median(c_all / c_render):.0f} % of its CPU time")

if __name__ == "__main__":
    main()
