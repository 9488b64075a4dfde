"""The paper's bench experiments (landsim.io.reproduce) on rendered images:
the whole chain -- render, detect, decode, RAC / refined solve, paper eq.
10-14 -- recovers the set attitude."""

from __future__ import annotations

import argparse
import csv
import json

import numpy as np
import pytest

from landsim.io import reproduce
from landsim.sensing.camera import project_points
from landsim.io.reproduce import BenchCase, bench_pose, run_reproduction
from landsim.target import load_target
from landsim.vision import attitude_from_camera

ANGLES = ("yaw", "pitch", "roll")


def _check_cases(rows, tol_deg):
    for r in rows:
        assert r["ok"], r
        assert r["n_wrong_ids"] == 0, r
        assert r["n_markers"] >= 12, r
        for s in ("rac", "refined"):
            for a in ANGLES:
                assert abs(r[f"{a}_{s}_err_deg"]) < tol_deg, (s, a, r)
                assert abs(r[f"{a}_deg"] - r[f"{a}_{s}_deg"] - r[f"{a}_{s}_err_deg"]) < 1e-9


def test_bench_geometry():
    paper = load_target("paper")
    for focal, expected_m in ((12.0, 1.18), (16.0, 1.53), (25.0, 2.32), (35.0, 3.0)):
        case = BenchCase("a", focal, 0.0, -25.0, 0.0)
        pose, intr, R_CA, d = bench_pose(paper, case)
        assert abs(d - expected_m) < 0.01
        # the optical axis passes through the board centre at distance d
        np.testing.assert_allclose(pose.to_camera(paper.centre_W_m[None])[0], [0.0, 0.0, d], atol=1e-12)
        # the attitude of the body is the set one (paper eq. 10-14)
        np.testing.assert_allclose(np.degrees(attitude_from_camera(pose.R_CW, R_CA)), [0.0, -25.0, 0.0], atol=1e-9)
        uv = project_points(paper.outline_W_m, pose=pose, intrinsics=intr)
        share = max(np.ptp(uv[:, 0]) / intr.width_px, np.ptp(uv[:, 1]) / intr.height_px)
        assert 0.5 <= d <= 3.0
        if d < 3.0:
            assert share == pytest.approx(reproduce.FRAME_SHARE, abs=1e-3)
        else:  # the 35 mm lens: clamped to the paper's 3 m, the board fills more
            assert reproduce.FRAME_SHARE < share < 0.95
    with pytest.raises(ValueError):
        BenchCase("x", 25.0, 0.0, 10.0, 0.0)  # camera looking up


def test_paper_figures_from_its_tables():
    f = reproduce.PAPER_FIGURES
    assert f["a_focal_lengths"]["pitch"] == pytest.approx((0.3575, 0.87), abs=1e-9)
    assert f["a_focal_lengths"]["roll"] == pytest.approx((0.40, 1.04), abs=1e-9)
    assert f["a_focal_lengths"]["yaw"] == pytest.approx((0.38, 1.32), abs=1e-9)
    assert f["c_table4_yaw_vs_pitch"]["yaw"][0] == pytest.approx(0.4933, abs=1e-3)  # the paper: 0.49
    assert f["c_table3_yaw_vs_roll"]["yaw"][0] == pytest.approx(0.4314, abs=1e-3)  # the paper: 0.43


def test_quick_reproduction_via_cli_helpers(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    reproduce.add_arguments(parser)
    out = tmp_path / "repro"
    args = parser.parse_args(["--out", str(out), "--quick"])
    assert reproduce.main(args) == 0
    printed = capsys.readouterr().out
    assert "| a_focal_lengths | pitch |" in printed

    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_cases"] == 13 and summary["n_failed"] == 0 and summary["n_wrong_ids"] == 0
    assert summary["max_abs_error_deg"]["refined"] < 0.1
    assert summary["max_abs_error_deg"]["rac"] < 0.1
    assert summary["experiments"]["a_focal_lengths"]["pitch"]["paper"]["mean_abs_deg"] == pytest.approx(0.3575)
    for name in ("cases.csv", "summary.md", "summary.csv", "table2_focal_lengths.md", "table2_focal_lengths.csv",
                 "fig6_yaw.csv", "table5_positions.md", "grid_pitch_roll.csv", "table3_yaw_vs_roll.md",
                 "table4_yaw_vs_pitch.csv", "fig6_yaw.png", "fig7_roll_at_pitch.png", "fig8_pitch_at_roll.png",
                 "fig9_roll_errors.png", "fig10_pitch_errors.png"):
        assert (out / name).stat().st_size > 0, name
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary files left
    for png in out.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with open(out / "cases.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 13
    table2 = (out / "table2_focal_lengths.md").read_text()
    assert "-24.900" in table2 and "-25.380" in table2  # the paper's values beside ours
    with open(out / "table2_focal_lengths.csv") as fh:
        t2 = list(csv.DictReader(fh))
    assert len(t2) == 2 * 3  # lenses 12 and 35 mm, three angles each


def test_full_grid_recovers_the_attitude(tmp_path):
    """Acceptance: all 59 cases (Tables 2-5, Figures 6-10) within 0.1 deg
    for both solvers, every case solved, no marker ever decoded to a wrong ID."""
    result = run_reproduction(tmp_path, quick=False, progress=False)
    assert result["n_cases"] == 59 and result["n_failed"] == 0 and result["n_wrong_ids"] == 0
    rows = result["cases"]
    _check_cases(rows, tol_deg=0.1)
    assert result["markers_min"] == 20  # the whole board decodes in every case
    assert result["centre_error_max_px"] < 0.1
    # far better than 0.1 deg in fact: the rendered chain's error is ~0.005 deg
    assert result["max_abs_error_deg"]["refined"] < 0.02
    # the refined solver's focal length on rendered images: measured max 0.08 % (mean 0.03 %)
    f_rel = [abs(r["f_refined_px"] / r["f_px_true"] - 1.0) for r in rows]
    assert max(f_rel) < 0.01
    assert result["focal_error_pct"]["refined"]["max_abs"] == pytest.approx(100.0 * max(f_rel))
    grid = [r for r in rows if r["experiment"] == "c"]
    assert len(grid) == 42
    assert {(r["pitch_deg"], r["roll_deg"]) for r in grid} == {
        (float(p), float(r)) for p in reproduce.GRID_PITCH_DEG for r in reproduce.GRID_ROLL_DEG
    }
    with open(tmp_path / "table5_positions.csv") as fh:
        assert len(list(csv.DictReader(fh))) == 12
    with open(tmp_path / "table3_yaw_vs_roll.csv") as fh:
        assert len(list(csv.DictReader(fh))) == 7
