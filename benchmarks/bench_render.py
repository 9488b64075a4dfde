"""Frames per second of landsim's Renderer next to bare pyrender.

For 640x480 and 1292x964: the Renderer drawing the landing target from the
default approach (100 m slant range, auto-zoom focal length), and a bare
pyrender scene of the same size (the same triangles, a random texture of the
same size, the same flags and camera) rendered from the same pose with
``OffscreenRenderer.render``, in the same process, in alternating rounds
(medians printed, the machine may be shared). Prints fps and the ratio
Renderer / bare: the Renderer's per-frame overhead (camera update, pose
conversion, contiguous RGB copy of the image).

Then flies a rendered `run` of the nominal scenario and prints the share of
its wall time spent rendering, and its wall time per rendered frame next to a
bare pyrender frame of a scene of the same size, as a ratio.

    python benchmarks/bench_render.py [--frames 10] [--rounds 5] [--target landing]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from landsim.sensing import camera as cam
from landsim.sensing.render import Renderer, _delete_offscreen, gl_camera_pose
from landsim.sensing.views import approach_view
from landsim.target import load_target

import pyrender  # noqa: E402  (landsim.sensing.render chose the EGL platform)


def approach_pose(target, sensor: cam.SensorConfig, slant_m: float = 100.0):
    view = approach_view(target, slant_m, sensor=sensor)
    return view.pose, view.intrinsics


def scene_size(renderer: Renderer) -> tuple[int, tuple[int, int]]:
    """(triangles, texture (H, W)) of a Renderer's scene."""
    n_tri, tex_shape = 0, (0, 0)
    for mesh_node in renderer.scene.mesh_nodes:
        for prim in mesh_node.mesh.primitives:
            n_tri += len(prim.indices)
            tex = prim.material.baseColorTexture
            if tex is not None:
                tex_shape = tex.source.shape[:2]
    return n_tri, tex_shape


def bare_scene(renderer: Renderer):
    """The same scene built directly with pyrender: the Renderer's vertex,
    colour and index arrays, and a random texture of the same size."""
    rng = np.random.default_rng(0)
    scene = pyrender.Scene(bg_color=[0.6, 0.75, 0.9, 1.0])
    for mesh_node in renderer.scene.mesh_nodes:
        for prim in mesh_node.mesh.primitives:
            tex = prim.material.baseColorTexture
            texture = None
            if tex is not None:
                noise = (rng.random(tex.source.shape[:2] + (3,)) > 0.5).astype(np.uint8) * 255
                texture = pyrender.Texture(source=noise, source_channels="RGB")
            material = pyrender.MetallicRoughnessMaterial(baseColorFactor=[1.0, 1.0, 1.0, 1.0], baseColorTexture=texture)
            scene.add(pyrender.Mesh(primitives=[pyrender.Primitive(
                positions=prim.positions, color_0=prim.color_0, texcoord_0=prim.texcoord_0,
                indices=prim.indices, material=material)]))
    camera = pyrender.IntrinsicsCamera(fx=1000.0, fy=1000.0, cx=320.0, cy=240.0, znear=1.0, zfar=10_000.0)
    node = scene.add(camera)
    return scene, camera, node


def fps(render_once, frames: int) -> float:
    t0 = time.perf_counter()
    for _ in range(frames):
        render_once()
    return frames / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=10, help="frames per round")
    parser.add_argument("--rounds", type=int, default=5, help="alternating rounds; medians are printed")
    parser.add_argument("--target", default="landing")
    args = parser.parse_args()
    target = load_target(args.target)
    print(f"target {target.name}; median of {args.rounds} alternating rounds of {args.frames} frames")
    print(f"{'size':>10} {'triangles':>9} {'texture':>11} {'Renderer fps':>13} {'bare fps':>9} {'ratio':>6}")
    for name in ("640x480", "1292x964"):
        sensor = cam.sensor_preset(name)
        pose, intr = approach_pose(target, sensor)
        renderer = Renderer(target=target, width_px=sensor.width_px, height_px=sensor.height_px)
        n_tri, tex_shape = scene_size(renderer)
        # bare pyrender: same triangles and texture size, same camera and flags
        scene, camera, node = bare_scene(renderer)
        offscreen = pyrender.OffscreenRenderer(viewport_width=sensor.width_px, viewport_height=sensor.height_px)
        camera.fx, camera.fy = intr.fx_px, intr.fy_px
        camera.cx, camera.cy = intr.cx_px + 0.5, intr.cy_px + 0.5
        camera.znear = 0.5 * -pose.p_W_m[2]
        scene.set_pose(node, gl_camera_pose(pose.R_WC, pose.p_W_m))

        def landsim_frame():
            renderer.render_pose(pose=pose, intrinsics=intr)

        def bare_frame():
            offscreen.render(scene, flags=pyrender.RenderFlags.FLAT)

        for warm_up in (landsim_frame, bare_frame, landsim_frame, bare_frame):  # uploads, shaders
            warm_up()
        rounds = np.array([(fps(landsim_frame, args.frames), fps(bare_frame, args.frames)) for _ in range(args.rounds)])
        # pyrender's delete() would terminate the EGL display under the open Renderer
        _delete_offscreen(offscreen, terminate_display=False)
        renderer.close()
        fps_landsim, fps_bare = np.median(rounds, axis=0)
        ratio = np.median(rounds[:, 0] / rounds[:, 1])
        tex = f"{tex_shape[1]}x{tex_shape[0]}"
        print(f"{name:>10} {n_tri:9d} {tex:>11} {fps_landsim:13.1f} {fps_bare:9.1f} {ratio:6.2f}")
    rendered_run_share(args.rounds)


def rendered_run_share(rounds: int) -> None:
    """Share of a rendered `run` (nominal, baseline autopilot, 1292x964) spent
    rendering, and the run's time per rendered frame next to a bare pyrender
    frame of a scene of the same size, measured in the same process."""
    from landsim.controllers import load_controller
    from landsim.scenario import load_scenario
    from landsim.sim import Simulation

    sc = load_scenario("nominal")
    shares, per_frame, bare_per_frame = [], [], []
    for _ in range(max(1, rounds // 2)):
        sim = Simulation(sc, seed=0, camera="render")
        renderer = sim.camera._renderer
        spent = [0.0, 0]
        inner = renderer.render_pose

        def timed(**kw):
            t = time.perf_counter()
            image = inner(**kw)
            spent[0] += time.perf_counter() - t
            spent[1] += 1
            return image

        renderer.render_pose = timed
        t0 = time.perf_counter()
        sim.run(load_controller("baseline"))
        wall = time.perf_counter() - t0
        shares.append(spent[0] / wall)
        per_frame.append(wall / spent[1])
        # bare pyrender, same scene size, same process
        sensor = cam.sensor_preset("1292x964")
        pose, intr = approach_pose(sim.camera.target, sensor)
        scene, camera, node = bare_scene(renderer)
        offscreen = pyrender.OffscreenRenderer(viewport_width=sensor.width_px, viewport_height=sensor.height_px)
        camera.fx, camera.fy, camera.cx, camera.cy = intr.fx_px, intr.fy_px, intr.cx_px + 0.5, intr.cy_px + 0.5
        camera.znear = 0.5 * -pose.p_W_m[2]
        scene.set_pose(node, gl_camera_pose(pose.R_WC, pose.p_W_m))
        offscreen.render(scene, flags=pyrender.RenderFlags.FLAT)
        bare_per_frame.append(1.0 / fps(lambda: offscreen.render(scene, flags=pyrender.RenderFlags.FLAT), 10))
        _delete_offscreen(offscreen, terminate_display=False)
        sim.close()
    share, run_pf, bare_pf = (float(np.median(v)) for v in (shares, per_frame, bare_per_frame))
    print(f"\nrendered run (nominal, 1292x964, {spent[1]} frames): rendering is {100 * share:.0f} % of the run's wall time")
    print(f"run wall time per rendered frame {1e3 * run_pf:.1f} ms, bare pyrender frame {1e3 * bare_pf:.1f} ms, "
          f"ratio {run_pf / bare_pf:.2f}")


if __name__ == "__main__":
    main()
