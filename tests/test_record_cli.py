"""`run --record` writes a recording that rerun verifies; `replay` rejects a missing file with exit 2."""

import json
import subprocess
import sys

from landsim.io.replay import verify


def test_run_record_and_replay_errors(tmp_path):
    rrd = tmp_path / "episode.rrd"
    proc = subprocess.run(
        [sys.executable, "-m", "landsim", "run", "crosswind", "--seed", "2", "--estimate", "--camera", "frames",
         "--record", str(rrd), "--out", str(tmp_path / "out")],
        capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["navigation"] == "estimate (vision: fast mode)"
    assert summary["estimation"]["vision_fixes_accepted"] > 100
    assert rrd.is_file() and rrd.stat().st_size > 100_000
    assert "verified without error" in verify(rrd)
    bad = subprocess.run([sys.executable, "-m", "landsim", "replay", str(tmp_path / "nope.rrd")],
                         capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=60)
    assert bad.returncode == 2 and "does not exist" in bad.stderr


def test_env_record_path_writes_one_recording_per_episode(tmp_path):
    import gymnasium as gym

    import landsim.envs  # noqa: F401  (registers the environments)
    from landsim.controllers import load_controller

    env = gym.make("landsim/ApproachFast-v0", observation="truth", record_path=str(tmp_path / "ep.rrd"))
    policy = load_controller("baseline_env")
    for seed in (0, 1):
        obs, info = env.reset(seed=seed)
        policy.reset(env.unwrapped.episode_scenario)
        done = False
        while not done:
            obs, r, terminated, truncated, info = env.step(policy(obs))
            done = terminated or truncated
    obs, info = env.reset(seed=2)  # a third episode, left unfinished
    env.step(env.action_space.sample() * 0.0)
    env.close()
    for name in ("ep.rrd", "ep-1.rrd", "ep-2.rrd"):
        assert "verified without error" in verify(tmp_path / name)
