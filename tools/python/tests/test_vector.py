"""VecEnv (C++ threads, auto-reset) and ParallelEnv (PettingZoo's parallel API)."""

import numpy as np
import pytest

import crowdgail
from conftest import SCENES

CIRCLE = SCENES / "circle_crossing.toml"
CROWDNAV = SCENES / "crowdnav_circle_crossing.toml"


def random_run(threads, steps=60):
    env = crowdgail.VecEnv(CIRCLE, 5, seed=20, threads=threads, controlled=(0, 1), observation="crowdgail")
    rng = np.random.default_rng(1)
    obs, info = env.reset()
    out = [obs]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, (5, 2, 2)).astype(np.float32))
        out += [obs, reward, terminated, truncated, info["final_observation"], info["episode"]]
    return out


def test_results_do_not_depend_on_threads():
    one, two = random_run(1), random_run(2)
    assert len(one) == len(two)
    for a, b in zip(one, two):
        np.testing.assert_array_equal(a, b)


def test_shapes_and_spaces():
    env = crowdgail.VecEnv(CROWDNAV, 3, observation="crowdnav", threads=2)
    obs, info = env.reset(seed=1000)
    assert obs.shape == (3, 1, 5, 14) and obs.dtype == np.float32
    assert env.single_observation_space.shape == (1, 5, 14) and env.action_space.shape == (3, 1, 2)
    assert list(info["episode"]) == [1000, 1001, 1002]
    obs, reward, terminated, truncated, info = env.step(np.zeros((3, 1, 2), np.float32))
    assert reward.shape == (3,) and terminated.dtype == bool and truncated.shape == (3,)
    assert info["rewards"].shape == (3, 1) and info["final_observation"].shape == obs.shape
    assert env.threads == 2 and env.num_envs == 3


def test_auto_reset_runs_the_next_seeds_like_env():
    """Environment e runs seeds seed + e, seed + e + E, ...: each equal to Env's episode."""
    E, seed = 3, 5
    vec = crowdgail.VecEnv(CROWDNAV, E, seed=seed, controlled=())
    vec.reset()
    paths = {e: [[vec.positions(e)]] for e in range(E)}
    seeds = {e: [seed + e] for e in range(E)}
    finals = {e: [] for e in range(E)}
    while min(len(s) for s in seeds.values()) < 3:
        _, _, terminated, truncated, info = vec.step(None)
        for e in range(E):
            if terminated[e] or truncated[e]:
                assert info["_final_observation"][e]
                seeds[e].append(seeds[e][-1] + E)
                paths[e].append([])
            paths[e][-1].append(vec.positions(e))
    for e in range(E):
        for k in range(2):  # two whole episodes of each environment
            single = crowdgail.Env(CROWDNAV, seed=seeds[e][k], controlled=())
            single.reset()
            expected = [single.positions()]
            done = False
            while not done:
                _, _, terminated, truncated, _ = single.step(None)
                done = terminated or truncated
                if not done:
                    expected.append(single.positions())
            # The step that ended an episode already shows the next episode's start.
            np.testing.assert_array_equal(np.array(paths[e][k]), np.array(expected))


def test_parallel_env_api():
    env = crowdgail.ParallelEnv(CIRCLE, seed=3, observation="crowdgail")
    obs, infos = env.reset()
    assert env.agents == env.possible_agents and env.agents[0] == "human_0"
    assert set(obs) == set(env.agents) and set(infos) == set(env.agents)
    for a in env.agents:
        assert obs[a].shape == env.observation_space(a).shape == (58,)
        assert env.action_space(a).shape == (2,)
    policy = crowdgail.load_policy(SCENES.parent / "assets/models/circle_crossing/crowdgail")
    steps = 0
    while env.agents:
        actions = {a: policy.act(obs[a]) for a in env.agents}
        obs, rewards, terminations, truncations, infos = env.step(actions)
        assert set(rewards) == set(terminations) == set(truncations) == set(obs) == set(actions)
        assert all(isinstance(r, float) for r in rewards.values())
        steps += 1
    assert 0 < steps <= 100
    with pytest.raises(KeyError):
        env.step({"human_99": np.zeros(2, np.float32)})


def test_parallel_env_names_the_robot():
    env = crowdgail.ParallelEnv(CROWDNAV, observation="crowdgail")
    env.reset(seed=1000)
    assert env.possible_agents == ["robot_0", "human_1", "human_2", "human_3", "human_4", "human_5"]
    # CrowdNav's layout has a row per visible other: the humans do not see the robot, so
    # their rows (4) and the robot's (5) cannot share one array.
    with pytest.raises(ValueError, match="different numbers of others"):
        crowdgail.ParallelEnv(CROWDNAV, observation="crowdnav")
