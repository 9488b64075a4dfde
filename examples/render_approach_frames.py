"""Render what the aircraft's camera sees on the default approach.

Places the aircraft on the 5 degree glide path at a few slant ranges, points
the gimbal at the target centre, sets the auto-zoom focal length, renders the
frame and writes it as PNG (with the projected marker centres drawn as small
red crosses, from the exact pinhole projection, for comparison).

    python examples/render_approach_frames.py [--target landing] [--out-dir /tmp]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from landsim.sensing import camera as cam
from landsim.frames import euler_to_R
from landsim.sensing.render import Renderer
from landsim.target import load_target


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--target", default="landing")
    parser.add_argument("--out-dir", type=Path, default=Path("."))
    parser.add_argument("--sensor", default="1292x964", choices=sorted(cam.SENSOR_PRESETS))
    args = parser.parse_args()
    target = load_target(args.target)
    sensor = cam.sensor_preset(args.sensor)
    gimbal = cam.Gimbal()
    zoom = cam.AutoZoom(lens=cam.ZoomLensConfig(), sensor=sensor)
    R_WA = euler_to_R(0.0, np.radians(-1.0), 0.0)  # wings level, pitch -1 deg
    glide = np.radians(5.0)
    with Renderer(target=target, width_px=sensor.width_px, height_px=sensor.height_px) as renderer:
        for slant_m in (150.0, 60.0, 25.0):
            p_W = slant_m * np.array([-np.cos(glide), 0.0, -np.sin(glide)])
            pan, tilt = gimbal.angles_to_point(R_WA=R_WA, p_W_aircraft_m=p_W, p_W_point_m=target.centre_W_m)
            pose = gimbal.config.camera_pose(R_WA=R_WA, p_W_aircraft_m=p_W, pan_rad=pan, tilt_rad=tilt)
            focal_mm = zoom.desired_focal_mm(outline_W_m=target.outline_W_m, pose=pose)
            intr = cam.Intrinsics.from_focal_length(sensor=sensor, focal_mm=focal_mm)
            image = Image.fromarray(renderer.render_pose(pose=pose, intrinsics=intr))
            draw = ImageDraw.Draw(image)
            for u, v in cam.project_points(target.marker_centres_W_m, pose=pose, intrinsics=intr):
                if np.isfinite(u):
                    draw.line([(u - 3, v), (u + 3, v)], fill=(255, 0, 0))
                    draw.line([(u, v - 3), (u, v + 3)], fill=(255, 0, 0))
            out = args.out_dir / f"{target.name}_{slant_m:.0f}m.png"
            image.save(out)
            print(f"{slant_m:5.0f} m  pan {np.degrees(pan):5.1f} deg  tilt {np.degrees(tilt):5.1f} deg  "
                  f"f {focal_mm:5.1f} mm  -> {out}")


if __name__ == "__main__":
    main()
