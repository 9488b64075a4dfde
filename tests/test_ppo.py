"""A short Stable-Baselines3 PPO run on the fast env: it trains, saves a .zip,
and the saved policy flies as a controller -- in process and through
``python -m landsim run --controller saved.zip`` (real JSBSim and torch)."""

from __future__ import annotations

import importlib.util
import json
import re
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
from landsim.envs.interface import OBSERVATION_FIELDS, OBSERVATION_VERSION
from landsim.envs.sb3 import PolicyController, read_env_settings
from landsim.io.report import summarise
from landsim.judge import PROJECT_BOUNDS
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


def _fresh_ppo(seed: int):
    """An untrained PPO as policies/train_ppo.py builds it (same seed: the same initial network)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env(APPROACH_FAST_ID, n_envs=1, seed=seed, env_kwargs={"observation": "estimate"})
    model = PPO("MlpPolicy", venv, n_steps=512, batch_size=64, gamma=0.995, seed=seed, device="cpu", verbose=0)
    venv.close()
    return model


def _fly_core_loop(policy_path, seed: int = 0):
    """The saved policy flown by the core loop on nominal; returns its summary (as summary.json holds it)."""
    sim = Simulation(load_scenario("nominal"), seed=seed)
    sim.run(load_controller(str(policy_path)))
    return json.loads(json.dumps(summarise(sim, controller=str(policy_path))))


def test_ppo_trains_and_saves(saved_policy):
    assert saved_policy.is_file() and saved_policy.stat().st_size > 10_000
    settings = read_env_settings(saved_policy)
    # the env settings read back as train_ppo.py's defaults and this landsim's observation version
    assert settings == {"env_id": APPROACH_FAST_ID, "action_mode": "surfaces", "observation": "estimate",
                        "observation_version": OBSERVATION_VERSION, "algorithm": "PPO"}
    controller = load_controller(str(saved_policy))
    model = controller.model
    assert model.observation_space.shape == (len(OBSERVATION_FIELDS),) and model.action_space.shape == (4,)
    assert model.num_timesteps == 2048  # it trained the steps asked for
    # ... and the saved network is the trained one, not its initialisation (4 updates moved it)
    trained = model.policy.state_dict()
    fresh_a, fresh_b = _fresh_ppo(0).policy.state_dict(), _fresh_ppo(0).policy.state_dict()
    assert all(np.array_equal(fresh_a[k].numpy(), fresh_b[k].numpy()) for k in fresh_a)  # the same initialisation
    moved = max(float(np.max(np.abs(trained[k].numpy() - fresh_a[k].numpy()))) for k in fresh_a)
    assert moved > 1e-3, moved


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
    assert read_env_settings(saved_attitude_policy)["action_mode"] == "attitude"
    # the env in attitude mode, flown by the model on its observation ...
    env = gym.make(APPROACH_FAST_ID, observation="truth", action_mode="attitude")
    obs, info = env.reset(seed=0)
    episode_seed = info["episode_seed"]
    actions, done = [], False
    while not done:
        action, _ = controller.model.predict(obs, deterministic=True)
        actions.append(np.asarray(action, dtype=np.float64))
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    env_log = env.unwrapped.sim.logged()
    env.close()
    # ... and the core loop, flown by the controller through the same inner loops: the same flight,
    # to a definite end (measured: out-of-bounds, touched down outside the runway after 22.7 s)
    sim = Simulation(load_scenario("nominal"), seed=episode_seed)
    sim.run(controller)
    sim_log = sim.logged()
    assert sim.outcome.value == info["outcome"] and info["outcome"] != "interrupted"
    for column in ("x_m", "y_m", "height_m", "elevator", "aileron", "throttle"):
        np.testing.assert_array_equal(sim_log[column], env_log[column])
    # the controls are the inner loops' outputs, not the actions passed through (as "surfaces" would)
    assert not np.allclose(sim_log["elevator"][1:], np.clip([a[0] for a in actions], -1, 1))


def test_cli_runs_a_saved_policy(saved_policy, tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "landsim", "run", "nominal", "--controller", str(saved_policy), "--camera", "off", "--out", str(out)],
        capture_output=True, text=True, timeout=300, cwd=REPO,
    )
    assert proc.returncode == 0, proc.stderr
    text = (out / "summary.json").read_text()
    summary = json.loads(text)
    assert summary["controller"] == str(saved_policy)
    # the CLI flies the policy exactly as the core loop does in process (measured: crashed, a
    # non-gear part on the ground after 8.6 s -- a policy trained for 2,048 steps does not land)
    assert summary == _fly_core_loop(saved_policy)
    assert summary["outcome"] != "interrupted" and summary["flight_time_s"] > 1.0
    # a deterministic policy: the same summary.json again, byte for byte
    again = tmp_path / "again"
    proc = subprocess.run(
        [sys.executable, "-m", "landsim", "run", "nominal", "--controller", str(saved_policy), "--camera", "off", "--out", str(again)],
        capture_output=True, text=True, timeout=300, cwd=REPO,
    )
    assert proc.returncode == 0, proc.stderr
    assert (again / "summary.json").read_text() == text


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
    # what the policy does on seed 0, flown here: the exit status is 0 exactly when that lands within bounds
    core = _fly_core_loop(saved_policy)
    env = gym.make(APPROACH_FAST_ID, **{k: read_env_settings(saved_policy)[k] for k in ("action_mode", "observation")})
    model = load_controller(str(saved_policy)).model
    obs, _ = env.reset(seed=0)
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(model.predict(obs, deterministic=True)[0])
        done = terminated or truncated
    env.close()
    through_env = {"outcome": info["outcome"], "touchdown": info["touchdown"]}  # measured: crashed both ways

    status = evaluate.main(["--scenarios", "nominal", "--seeds", "1", "--controller", str(saved_policy), "--compare"])
    out = capsys.readouterr().out
    assert "comparison over 1 seeds" in out and "baseline" in out and saved_policy.name in out
    assert re.search(rf"^nominal\s+0\s+{re.escape(core['outcome'])}\s", out, re.MULTILINE), out
    assert status == (0 if PROJECT_BOUNDS.contains(core["outcome"], core["touchdown"]) else 1)
    # the comparison's baseline column landed its seed within bounds
    assert re.search(r"within bounds\s+[01]/1\s+1/1\s*$", out, re.MULTILINE), out
    status = evaluate.main(["--scenarios", "nominal", "--seeds", "1", "--controller", str(saved_policy), "--env"])
    out = capsys.readouterr().out
    assert re.search(rf"^nominal\s+0\s+{re.escape(through_env['outcome'])}\s", out, re.MULTILINE), out
    assert status == (0 if PROJECT_BOUNDS.contains(through_env["outcome"], through_env["touchdown"]) else 1)
