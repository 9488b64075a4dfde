"""How many markers of a target can be decoded along the default approach?

Flies the default approach geometrically (no dynamics): a 5 degree glide
path towards the aim point at the W origin (the target centre), from
x = -400 m at 14 m/s, wings level, pitch -1 deg. The camera (paper sensor
1292 x 964, 8-200 mm zoom, auto-zoom share 0.7, gimbal at the default nose
mount) runs at 15 frames/s with its rate limits. For every frame from the
start of the vision phase (150 m slant range) to 5 m, each marker is checked
against the decodability criterion:

* the whole marker (its outer ellipse) is in front of the camera and inside
  the image with a 2 px border, and
* every ring dot and the initial point images with a minor axis >= 3 px
  (from the exact local Jacobian of the projection at the dot's centre).

Writes a plot (default ``targets/landing_visibility.png``) of the number of
decodable markers, the minor axes of marker and ring-dot images, and the
focal length, against slant range; prints the numbers at a few ranges.

    python examples/landing_target_visibility.py [--target landing] [--out PNG]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from landsim.sensing import camera as cam
from landsim.frames import euler_to_R
from landsim.fileio import atomic_path
from landsim.paths import targets_dir
from landsim.target import Target, load_target
from landsim.vision.fast import marker_view, minor_axes_px

GLIDE_PATH_RAD = np.radians(5.0)
AIRSPEED_MPS = 14.0
START_X_M = -400.0
PITCH_RAD = np.radians(-1.0)
FRAME_RATE_HZ = 15.0
VISION_START_M = 150.0
END_SLANT_M = 5.0
MIN_DOT_PX = 3.0
BORDER_PX = 2.0
FRAME_SHARE = 0.7


def fly_approach(target: Target) -> dict[str, np.ndarray]:
    """Per frame within the vision phase: slant range, x, focal length,
    counts and sizes."""
    sensor = cam.SensorConfig()
    lens = cam.ZoomLensConfig()
    gimbal = cam.Gimbal(config=cam.GimbalConfig())
    zoom = cam.AutoZoom(lens=lens, sensor=sensor, config=cam.AutoZoomConfig(frame_share=FRAME_SHARE), focal_mm=lens.focal_max_mm)
    R_WA = euler_to_R(0.0, PITCH_RAD, 0.0)
    dt = 1.0 / FRAME_RATE_HZ
    rows = []
    x = START_X_M
    while True:
        p_W = np.array([x, 0.0, x * np.tan(GLIDE_PATH_RAD)])  # z down: negative height
        gimbal.step(R_WA=R_WA, p_W_aircraft_m=p_W, p_W_point_m=target.centre_W_m, dt_s=dt)
        pose = gimbal.camera_pose(R_WA=R_WA, p_W_aircraft_m=p_W)
        focal_mm = zoom.step(outline_W_m=target.outline_W_m, pose=pose, dt_s=dt)
        slant = float(np.linalg.norm(pose.p_W_m - target.centre_W_m))
        if slant < END_SLANT_M:
            break
        if slant <= VISION_START_M:
            intr = cam.Intrinsics.from_focal_length(sensor=sensor, focal_mm=focal_mm)
            views = [marker_view(target, m.marker_id, pose=pose, intrinsics=intr, min_dot_px=MIN_DOT_PX, border_px=BORDER_PX)
                     for m in target.markers]
            seen = [m for m, v in zip(target.markers, views) if v.in_frame]
            dots = np.array([v.dot_minor_px for v in views if v.in_frame]) if seen else np.array([np.nan])
            # minor axis of each marker's outer ellipse (semi-axes stretch * R along x, R along y)
            R = target.marker_radius_m
            mk = minor_axes_px(pose, intr, np.array([m.centre_W_m for m in seen]), np.array([target.stretch_x * R, R])) \
                if seen else np.array([np.nan])
            rows.append(
                (slant, x, focal_mm, len(seen), sum(v.decodable for v in views),
                 np.min(dots), np.median(dots), np.min(mk), np.median(mk))
            )
        x += AIRSPEED_MPS * dt * np.cos(GLIDE_PATH_RAD)
    keys = ("slant_m", "x_m", "focal_mm", "n_in_frame", "n_decodable", "dot_min_px", "dot_median_px", "marker_min_px", "marker_median_px")
    data = np.array(rows)
    return {k: data[:, i] for i, k in enumerate(keys)}


def plot(target: Target, run: dict[str, np.ndarray], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = run["slant_m"]
    fig, axes = plt.subplots(3, 1, figsize=(8.0, 9.5), sharex=True)
    ax = axes[0]
    ax.plot(s, run["n_in_frame"], color="0.6", label="whole marker in frame")
    ax.plot(s, run["n_decodable"], color="C0", lw=2, label=f"decodable (ring dots >= {MIN_DOT_PX:g} px)")
    ax.axhline(8, color="C3", ls="--", lw=1, label="requirement: 8")
    ax.set_ylabel("markers")
    ax.set_ylim(0, len(target.markers) + 1)
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title(
        f"target '{target.name}' on the default approach (5 deg, 14 m/s), 1292x964 px, "
        f"auto-zoom share {FRAME_SHARE:g}",
        fontsize=9,
    )
    ax = axes[1]
    ax.semilogy(s, run["marker_median_px"], color="C1", label="marker minor axis, median")
    ax.semilogy(s, run["marker_min_px"], color="C1", ls=":", label="marker minor axis, min")
    ax.semilogy(s, run["dot_median_px"], color="C2", label="ring-dot minor axis, median")
    ax.semilogy(s, run["dot_min_px"], color="C2", ls=":", label="ring-dot minor axis, min")
    ax.axhline(MIN_DOT_PX, color="C3", ls="--", lw=1, label=f"criterion {MIN_DOT_PX:g} px")
    ax.set_ylabel("image size [px]\n(markers in frame)")
    ax.legend(loc="upper left", fontsize=8, ncol=2)
    ax = axes[2]
    ax.plot(s, run["focal_mm"], color="C4")
    ax.set_ylabel("focal length [mm]")
    ax.set_xlabel("slant range to the target centre [m]")
    ax.set_xlim(VISION_START_M, 0.0)
    for a in axes:
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    try:
        with atomic_path(out) as tmp:
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--target", default="landing")
    parser.add_argument("--out", type=Path, default=None, help="PNG (default targets/<target>_visibility.png)")
    args = parser.parse_args()
    target = load_target(args.target)
    out = args.out or targets_dir() / f"{target.name}_visibility.png"
    run = fly_approach(target)
    plot(target, run, out)
    print(f"target {target.name}: {len(target.markers)} markers, board {target.board_size_m[0]:.1f} x {target.board_size_m[1]:.1f} m")
    print(" slant_m   x_m  focal_mm  in_frame  decodable  dot_min_px  dot_med_px  marker_min_px")
    for r in (150, 125, 100, 75, 60, 50, 40, 30, 25, 20, 15, 10, 5):
        i = int(np.argmin(np.abs(run["slant_m"] - r)))
        print(
            f"{run['slant_m'][i]:8.1f} {run['x_m'][i]:6.1f} {run['focal_mm'][i]:8.1f} {run['n_in_frame'][i]:9.0f} "
            f"{run['n_decodable'][i]:10.0f} {run['dot_min_px'][i]:11.1f} {run['dot_median_px'][i]:11.1f} {run['marker_min_px'][i]:14.1f}"
        )
    below = run["slant_m"][run["n_decodable"] < 8]
    first_below = below.max() if below.size else 0.0
    print(f">= 8 markers decodable in every frame from {VISION_START_M:.0f} m slant range until {first_below:.1f} m "
          f"(the first frame with fewer); fewest over 150..25 m: {run['n_decodable'][run['slant_m'] >= 25].min():.0f}")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
