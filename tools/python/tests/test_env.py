"""crowdgail.Env: Gymnasium's API, shapes and dtypes, determinism, equality with `crowdgail expert`."""

import numpy as np
import pytest

import crowdgail
from conftest import SCENES

CIRCLE = SCENES / "circle_crossing.toml"
CROWDNAV = SCENES / "crowdnav_circle_crossing.toml"


def run_all(env, seed, policy=None):
    """One episode; returns the positions after reset and after every step, (steps+1, n, 2)."""
    obs, info = env.reset(seed=seed)
    out = [env.positions()]
    while True:
        action = None if policy is None else policy(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        out.append(env.positions())
        if terminated or truncated:
            return np.array(out), terminated, truncated


@pytest.mark.parametrize("scene", [CIRCLE, CROWDNAV, SCENES / "bottleneck.toml"])
def test_controlled_none_is_bit_identical_to_expert(cli, tmp_path, scene):
    csv = tmp_path / "expert.csv"
    cli("expert", "--scene", scene, "--episodes", 2, "--seed", 7, "--out", csv, "--threads", 1)
    rows = crowdgail.read_trajectories(csv)
    rows = {k: np.asarray(rows[k]) for k in ("episode", "agent", "step", "x", "y", "vx", "vy")}
    env = crowdgail.Env(scene, seed=7, controlled=())
    for episode in (7, 8):
        env.reset()  # the next seed, as `expert --episodes 2 --seed 7` runs them
        assert env.episode == episode
        positions, velocities = [env.positions()], [env.velocities()]
        while True:
            _, _, terminated, truncated, _ = env.step(None)
            positions.append(env.positions())
            velocities.append(env.velocities())
            if terminated or truncated:
                break
        positions, velocities = np.array(positions), np.array(velocities)
        mine = rows["episode"] == episode
        assert mine.sum() > 0
        step, agent = rows["step"][mine], rows["agent"][mine]
        assert step.max() == len(positions) - 1
        np.testing.assert_array_equal(positions[step, agent, 0], rows["x"][mine])
        np.testing.assert_array_equal(positions[step, agent, 1], rows["y"][mine])
        np.testing.assert_array_equal(velocities[step, agent, 0], rows["vx"][mine])
        np.testing.assert_array_equal(velocities[step, agent, 1], rows["vy"][mine])


@pytest.mark.parametrize("observation,shape", [("memorygail", (1, 30)), ("crowdgail", (1, 58)), ("crowdnav", (1, 4, 14))])
def test_api_shapes_and_dtypes(observation, shape):
    env = crowdgail.Env(CIRCLE, observation=observation)
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and obs.shape == shape
    assert env.observation_space.shape == shape and env.action_space.shape == (1, 2)
    assert info["episode"] == 3
    obs, reward, terminated, truncated, info = env.step(np.zeros((1, 2), np.float32))
    assert obs.shape == shape and isinstance(reward, float)
    assert isinstance(terminated, bool) and isinstance(truncated, bool)
    assert info["rewards"].shape == (1,) and info["agent_done"].dtype == bool
    for key in ("collisions", "comfort", "contacts"):
        assert isinstance(info[key], list)
    n = env.num_agents
    assert env.positions().shape == (n, 2) and env.positions().dtype == np.float64
    assert env.velocities().shape == (n, 2)
    assert list(env.agent_ids()) == list(range(n))
    assert env.time == pytest.approx(0.25)


def test_same_seed_same_episode():
    def episode():
        env = crowdgail.Env(CIRCLE, controlled=(0, 2), observation="crowdgail")
        rng = np.random.default_rng(5)
        return run_all(env, 11, lambda obs: rng.uniform(-1, 1, (2, 2)).astype(np.float32))[0]

    np.testing.assert_array_equal(episode(), episode())


def test_crowdnav_layout_and_reward():
    env = crowdgail.Env(CROWDNAV, observation="crowdnav")
    obs, _ = env.reset(seed=1000)
    assert obs.shape == (1, 5, 14)  # the robot sees the five humans
    robot = obs[0, 0]
    np.testing.assert_allclose(robot[:9], [0, -4, 0, 0, 0.3, 0, 4, 1, np.pi / 2], atol=1e-6)
    np.testing.assert_allclose(obs[0, :, 9:11], env.positions()[1:].astype(np.float32))
    # Straight at the goal through the crowd: CrowdNav's rewards are 0, a discomfort
    # penalty (dmin - 0.2) * 0.5 * 0.25 in (-0.025, 0), and at the end 1 or -0.25.
    rewards = []
    while True:
        obs, reward, terminated, truncated, info = env.step(np.array([[0.0, 1.0]], np.float32))
        rewards.append(reward)
        if terminated or truncated:
            break
    *middle, last = rewards
    assert all(-0.025 < r <= 0 for r in middle)
    assert last in (1.0, -0.25) and terminated


def test_controlled_agent_follows_action():
    env = crowdgail.Env(CROWDNAV, observation="crowdnav")
    env.reset(seed=1000)
    start = env.positions()[0]
    env.step(np.array([[0.0, 1.0]], np.float32))
    np.testing.assert_allclose(env.positions()[0], start + [0, 0.25], atol=1e-12)
    np.testing.assert_allclose(env.velocities()[0], [0, 1], atol=1e-12)


def test_crowdnav_discomfort_is_crowdnavs_formula():
    """Recomputes CrowdSim.step's dmin in numpy from the state before each step."""
    env = crowdgail.Env(CROWDNAV, observation="crowdnav")
    checked = 0
    for seed in range(1000, 1010):
        env.reset(seed=seed)
        action = np.array([[0.3, 0.9]], np.float32)
        done = False
        while not done:
            p, v = env.positions(), env.velocities()
            rel = p[1:] - p[0]
            end = rel + (v[1:] - action[0].astype(np.float64)) * 0.25
            seg = end - rel
            u = np.clip(-(rel * seg).sum(1) / np.maximum((seg * seg).sum(1), 1e-300), 0, 1)
            dmin = (np.hypot(*(rel + u[:, None] * seg).T) - 0.6).min()
            _, reward, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
            if not done and dmin < 0.2:
                assert reward == pytest.approx((dmin - 0.2) * 0.5 * 0.25, abs=1e-12)
                checked += 1
            elif not done:
                assert reward == 0.0
    assert checked > 0


def test_learner_reward_is_the_rollouts_penalty():
    """crowdgail layout: reward = -(0.3 * depth per comfort violation + 1.0 at a collision),
    CrowdGAIL's defaults (learn::run_task's penalty), from the step's own audit events."""
    env = crowdgail.Env(CIRCLE, controlled=(0, 1, 2, 3, 4), observation="crowdgail")
    env.reset(seed=4)
    straight = np.tile(np.array([[1.0, 0.0]], np.float32), (5, 1))  # the goal frame: x is toward the goal
    seen = 0
    done = False
    while not done:
        _, reward, terminated, truncated, info = env.step(straight)
        done = terminated or truncated
        for k in range(5):
            depth = sum((0.2 - e[4]) / 0.2 for e in info["comfort"] if k in (e[2], e[3]))
            hit = any(k in (e[2], e[3]) for e in info["collisions"] + info["contacts"])
            assert info["rewards"][k] == pytest.approx(-(0.3 * depth + 1.0 * hit), abs=1e-12)
            seen += depth > 0 or hit
        assert reward == pytest.approx(info["rewards"].sum())
    assert seen > 0


def test_spaces_contain_what_the_env_gives():
    env = crowdgail.Env(CROWDNAV, observation="crowdnav")
    obs, _ = env.reset(seed=1001)
    assert env.observation_space.contains(obs)
    env.action_space.seed(0)
    action = env.action_space.sample()
    assert env.action_space.contains(action) and action.dtype == np.float32
    obs, *_ = env.step(action)
    assert env.observation_space.contains(obs)
