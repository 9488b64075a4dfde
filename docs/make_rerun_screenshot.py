"""Make docs/rerun_viewer.png: a recorded episode open in the Rerun viewer.

Flies the rendered ``nominal`` episode into a recording (or takes ``--rrd``),
opens it in the viewer bundled with rerun-sdk, run headless (no window, no X
server: it draws with whatever Vulkan adapter there is -- on a CPU machine
Mesa's lavapipe, Debian package ``mesa-vulkan-drivers``), bound to 127.0.0.1,
moves the time cursor to ``--time`` seconds of sim time and saves the
viewer's own screenshot, at most 1600 px wide and under 500 KB.

    python docs/make_rerun_screenshot.py [--rrd FILE] [--time 26] [--out docs/rerun_viewer.png]

The viewer is driven through rerun-sdk's (experimental) ``ViewerClient``.
"""

from __future__ import annotations

import argparse
import io
import subprocess
import tempfile
import time
from pathlib import Path

from PIL import Image
from rerun.experimental import ViewerClient

from landsim.controllers import load_controller
from landsim.io.recorder import Recorder
from landsim.io.replay import _cli_env, _free_port, _listening, rerun_cli_path
from landsim.io.report import summarise
from landsim.scenario import load_scenario
from landsim.sim import Simulation

MAX_BYTES = 500_000


def record_nominal(path: Path) -> None:
    sc = load_scenario("nominal")
    sim = Simulation(sc, seed=0, camera="render")
    ctl = load_controller("baseline")
    try:
        with Recorder(path, scenario=sc, recording_name="nominal seed 0") as rec:
            r = sim.reset()
            rec.log_reset(r)
            ctl.reset(sc)
            while not r.done:
                c = ctl.act(r.nav)
                r = sim.step(c)
                rec.log_step(r, c)
            rec.close(summarise(sim, controller="baseline"))
    finally:
        sim.close()


def screenshot(rrd: Path, *, t_s: float, size: str) -> bytes:
    """PNG of the headless viewer showing ``rrd`` at sim time ``t_s``."""
    port = _free_port()
    cmd = [str(rerun_cli_path()), "--headless", "--bind", "127.0.0.1", "--port", str(port),
           "--window-size", size, "--hide-welcome-screen"]
    viewer = subprocess.Popen(cmd, env=_cli_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not _listening(port):
            if viewer.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"the headless viewer did not start: {' '.join(cmd)}")
            time.sleep(0.2)
        client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
        client.open(str(rrd))
        while not any(r.timelines for r in client.get_state().recordings):
            if time.monotonic() > deadline:
                raise RuntimeError(f"the viewer did not load {rrd}")
            time.sleep(0.5)
        client.set_time("sim", duration=t_s, play_state="paused")
        time.sleep(3.0)  # let the views fetch their data and draw
        return client.take_screenshot(max_size=int(size.split("x")[0]))
    finally:
        viewer.terminate()
        viewer.wait(timeout=20)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rrd", type=Path, default=None, help="recording to show (default: record the nominal episode)")
    ap.add_argument("--time", type=float, default=26.0, help="sim time shown [s] (default 26: short final, camera on)")
    ap.add_argument("--size", default="1600x900", help="viewer window size in points (default 1600x900)")
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("rerun_viewer.png"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rrd = args.rrd
        if rrd is None:
            rrd = Path(tmp) / "nominal.rrd"
            record_nominal(rrd)
        png = screenshot(rrd, t_s=args.time, size=args.size)
    image = Image.open(io.BytesIO(png)).convert("RGB")
    buf = io.BytesIO()
    image.save(buf, format="PNG", optimize=True)
    if buf.tell() > MAX_BYTES:  # a dark UI quantises to 256 colours without visible loss
        buf = io.BytesIO()
        image.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(buf, format="PNG", optimize=True)
    args.out.write_bytes(buf.getvalue())
    print(f"wrote {args.out} ({image.width} x {image.height}, {buf.tell() / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
