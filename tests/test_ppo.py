"""A short Stable-Baselines3 PPO run on the fast env: it trains, saves a .zip,
and the saved policy flies as a controller -- in process and through
``python -m landsim run --controller saved.zip`` (real JSBSim and torch)."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import landsim.envs  # noqa: F401  (registers the IDs)
from landsim.controllers import load_controller
from landsim.world.dynamics import Controls
from landsim.envs import APPROACH_FAST_ID
from landsim.envs.sb3 import PolicyController, read_env_settings
from landsim.scenario import load_scenario
from landsim.sim import Simulation

REPO = Path(__file__).resolve().parents[1]


def _load_script(name: str):
    spec = importlib.util.spec_from_file_location(f"landsim_test_{name}", REPO / "policies" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def saved_policy(tmp_path_factory):
    """PPO trained for 2,048 steps (4 updates of 512), saved as a .zip."""
    out = tmp_path_factory.mktemp("ppo") / "ppo.zip"
    train = _load_script("train_ppo")
    assert train.main(["--steps", "2048", "--n-steps", "512", "--seed", "0", "--out", str(out), "--eval-episodes", "1"]) == 0
    return out


@pytest.fixture(scope="module")
def saved_attitude_policy(tmp_path_factory):
    out = tmp_path_factory.mktemp("ppo_att") / "ppo_attitude.zip"
    train = _load_script("train_ppo")
    assert train.main(["--steps", "512", "--n-steps", "256", "--action-mode", "attitude", "--out", str(out),
                       "--eval-episodes", "0"]) == 0
    return out


def test_ppo_trains_and_saves(saved_policy):
    assert saved_policy.is_file() and saved_policy.stat().st_size > 10_000
    settings = read_env_settings(saved_policy)
    assert settings["env_id"] == APPROACH_FAST_ID and settings["action_mode"] == "surfaces"
    assert settings["algorithm"] == "PPO"


def test_saved_policy_is_a_controller_that_flies_like_the_env(saved_policy):
    controller = load_controller(str(saved_policy))
    assert isinstance(controller, PolicyController)
    # the env, flown by the model on its observation ...
    env = gym.make(APPROACH_FAST_ID, observation="truth")  # the core loop below flies on the truth too
    obs, info = env.reset(seed=0)
    episode_seed = info["episode_seed"]
    done = False
    while not done:
        action, _ = controller.model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    env_log = env.unwrapped.sim.logged()
    # ... and the core loop, flown by the controller on the NavState: the same flight
    sim = Simulation(load_scenario("nominal"), seed=episode_seed)
    sim.run(controller)
    sim_log = sim.logged()
    assert sim.outcome.value == info["outcome"]
    for column in ("x_m", "y_m", "height_m", "elevator", "throttle"):
        np.testing.assert_array_equal(sim_log[column], env_log[column])
    controller.reset(load_scenario("nominal"))
    assert isinstance(controller.act(sim.reset().nav), Controls)


def test_attitude_policy_flies_as_a_controller(saved_attitude_policy):
    controller = load_controller(str(saved_attitude_policy))
    assert controller.interface.action_mode == "attitude"
    sim = Simulation(load_scenario("nominal"), seed=0)
    sim.run(controller)
    assert sim.outcome.value in ("landed", "crashed", "out-of-bounds", "timeout")


def test_cli_runs_a_saved_policy(saved_policy, tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "landsim", "run", "nominal", "--controller", str(saved_policy), "--camera", "off", "--out", str(out)],
        capture_output=True, text=True, timeout=300, cwd=REPO,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["controller"] == str(saved_policy)
    assert summary["outcome"] in ("landed", "crashed", "out-of-bounds", "timeout")


def test_cli_rejects_a_bad_zip(tmp_path):
    bad = tmp_path / "not_a_policy.zip"
    bad.write_bytes(b"not a zip")
    proc = subprocess.run(
        [sys.executable, "-m", "landsim", "run", "--controller", str(bad), "--camera", "off", "--out", str(tmp_path / "o")],
        capture_output=True, text=True, timeout=300, cwd=REPO,
    )
    assert proc.returncode == 2 and "not a Stable-Baselines3 .zip" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_evaluate_compares_a_saved_policy_with_the_baseline(saved_policy, capsys):
    evaluate = _load_script("evaluate")
    status = evaluate.main(["--scenarios", "nominal", "--seeds", "1", "--controller", str(saved_policy), "--compare"])
    out = capsys.readouterr().out
    assert "comparison over 1 seeds" in out and "baseline" in out and saved_policy.name in out
    assert status in (0, 1)
    status = evaluate.main(["--scenarios", "nominal", "--seeds", "1", "--controller", str(saved_policy), "--env"])
    assert status in (0, 1)
