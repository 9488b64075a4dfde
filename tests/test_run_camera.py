"""`run` renders camera frames in the vision phase; a saved frame shows the target where the geometry says."""

import json
import subprocess
import sys

import cv2
import numpy as np

from landsim.sensing.camera import CameraPose, Intrinsics, project_points
from landsim.target import load_target


def test_run_saves_frames_that_match_the_geometry(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "landsim", "run", "nominal", "--out", str(out)],
        capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "landed"
    # 20 Hz in the vision phase: from 150 m slant range to touchdown, ~10 s
    assert 150 <= summary["camera"]["frames_rendered"] <= 260
    index = json.loads((out / "frames" / "index.json").read_text())
    assert len(index["frames"]) >= 5 and (out / "camera.png").is_file()
    target = load_target(index["target"])
    for entry in index["frames"]:
        if entry["slant_range_m"] < 30:  # the closest frame has markers out of the frame
            continue
        image = cv2.imread(str(out / "frames" / entry["file"]), cv2.IMREAD_GRAYSCALE)
        K = np.array(entry["K"])
        intr = Intrinsics.from_K(K, width_px=image.shape[1], height_px=image.shape[0])
        pose = CameraPose(R_WC=np.array(entry["R_WC"]), p_W_m=np.array(entry["p_W_camera_m"]))
        uv = project_points(target.marker_centres_W_m, pose=pose, intrinsics=intr)
        # the centre discs are the largest white blobs on the black board
        outline = project_points(target.outline_W_m, pose=pose, intrinsics=intr).astype(np.float32)
        n, labels, stats, centroids = cv2.connectedComponentsWithStats((image > 200).astype(np.uint8))
        on_board = [i for i in range(1, n) if cv2.pointPolygonTest(outline, tuple(map(float, centroids[i])), False) > 0]
        on_board.sort(key=lambda i: -stats[i, cv2.CC_STAT_AREA])
        big = centroids[on_board[: len(uv)]]
        for p in uv:
            d = np.min(np.linalg.norm(big - p, axis=1))
            assert d < 1.5, f"{entry['file']}: no centre disc within 1.5 px of the projected centre {p} ({d:.2f} px)"


def test_target_sheet_cli(tmp_path):
    out = tmp_path / "paper.png"
    proc = subprocess.run([sys.executable, "-m", "landsim", "target", "paper", "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    image = cv2.imread(str(out))
    assert image is not None and image.shape[1] > 3000  # 1:1 at 300 dpi: the 360 mm board is ~4250 px wide
    bad = subprocess.run([sys.executable, "-m", "landsim", "target", "nosuch", "--out", str(tmp_path / "x.png")], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "unknown target" in bad.stderr
    assert not (tmp_path / "x.png").exists()
