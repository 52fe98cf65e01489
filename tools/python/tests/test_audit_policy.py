"""crowdgail.audit against `crowdgail audit`, read_trajectories, and load_policy's actions
against the C++ rollout of assets/models/circle_crossing."""

import json

import numpy as np
import pytest

import crowdgail
from conftest import MODELS, SCENES

CIRCLE = SCENES / "circle_crossing.toml"


def columns(path):
    rows = crowdgail.read_trajectories(path)
    return {k: np.asarray(rows[k]) for k in rows}


def to_arrays(rows, episode):
    """(steps, agents, 2) positions with NaN where an agent has no row, and (agents,) radii."""
    mine = rows["episode"] == episode
    step, agent = rows["step"][mine], rows["agent"][mine]
    positions = np.full((step.max() + 1, agent.max() + 1, 2), np.nan)
    positions[step, agent, 0] = rows["x"][mine]
    positions[step, agent, 1] = rows["y"][mine]
    radii = np.zeros(agent.max() + 1)
    radii[agent] = rows["radius"][mine]
    return positions, radii


def write_csv(path, positions, radii, dt=0.25):
    lines = ["episode,agent,step,t,x,y,vx,vy,goal_x,goal_y,radius"]
    for k in range(positions.shape[0]):
        for i in range(positions.shape[1]):
            x, y = positions[k, i]
            lines.append(f"0,{i},{k},{k * dt!r},{x!r},{y!r},0,0,0,0,{radii[i]!r}")
    path.write_text("\n".join(lines) + "\n")


def cli_audit(cli, csv, tmp_path, *args):
    out = tmp_path / "audit.json"
    cli("audit", csv, "--json", out, *args)
    return json.loads(out.read_text())


def test_audit_equals_cli_on_expert_episodes(cli, tmp_path):
    csv = tmp_path / "e.csv"
    cli("expert", "--scene", SCENES / "crowdnav_circle_crossing.toml", "--episodes", 1, "--seed", 1003, "--out", csv)
    expected = cli_audit(cli, csv, tmp_path)
    positions, radii = to_arrays(columns(csv), 1003)
    mine = crowdgail.audit(positions, radii, comfort=0.2, episode=1003)
    assert mine["collisions"] == expected["collisions"] and mine["comfort_violations"] == expected["comfort_violations"]
    assert mine["summary"] == expected["summary"]
    assert len(mine["collisions"]) + len(mine["comfort_violations"]) > 0  # the check has events to compare


def test_audit_equals_cli_with_overlaps_and_obstacles(cli, tmp_path):
    rng = np.random.default_rng(3)
    positions = np.cumsum(rng.normal(0, 0.2, (40, 6, 2)), axis=0) + rng.uniform(-1.5, 1.5, (1, 6, 2))
    radii = rng.uniform(0.2, 0.4, 6)
    csv = tmp_path / "walk.csv"
    write_csv(csv, positions, radii)
    scene = SCENES / "bottleneck.toml"
    expected = cli_audit(cli, csv, tmp_path, "--scene", scene, "--comfort", 0.3)
    mine = crowdgail.audit(positions, radii, comfort=0.3, obstacles=str(scene))
    assert len(mine["collisions"]) > 0
    assert mine == expected
    assert crowdgail.audit(positions, radii, swept=False)["collisions"] == \
        cli_audit(cli, csv, tmp_path, "--sampled")["collisions"]


def test_audit_obstacle_arrays_and_absent_agents():
    # One agent walks through a unit square; the other is absent (NaN) after step 1.
    positions = np.array([[[-2.0, 0.0], [5, 5]], [[-1.0, 0.0], [np.nan, np.nan]], [[0.0, 0.0], [np.nan, np.nan]]])
    square = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    report = crowdgail.audit(positions, np.array([0.3, 0.3]), comfort=0.25, obstacles=[square])
    assert [(e["step"], e["b"]) for e in report["collisions"]] == [(2, "obstacle:0")]
    assert [(e["step"], e["b"]) for e in report["comfort_violations"]] == [(1, "obstacle:0")]
    assert report["comfort_violations"][0]["distance"] == pytest.approx(0.2)
    assert report["steps"] == 3


def test_read_trajectories_columns(cli, tmp_path):
    csv = tmp_path / "e.csv"
    cli("expert", "--scene", CIRCLE, "--episodes", 1, "--seed", 0, "--out", csv)
    rows = columns(csv)
    assert {"episode", "agent", "step", "t", "x", "y", "vx", "vy", "goal_x", "goal_y", "radius"} <= set(rows)
    assert rows["x"].dtype == np.float64 and rows["step"].dtype.kind == "i"
    assert len(rows["x"]) == len(csv.read_text().splitlines()) - 1


def test_policy_actions_equal_cpp_rollout(cli, tmp_path):
    demos, rollout = tmp_path / "test.csv", tmp_path / "rollout.csv"
    cli("expert", "--scene", CIRCLE, "--episodes", 2, "--seed", 100, "--out", demos)
    cli("rollout", "--model", MODELS / "crowdgail", "--scene", CIRCLE, "--demos", demos, "--out", rollout,
        "--threads", 1)
    expected = columns(rollout)
    policy = crowdgail.load_policy(MODELS / "crowdgail")
    assert policy.algo == "crowdgail" and policy.obs_dim == 58
    for episode in (100, 101):
        probe = crowdgail.Env(CIRCLE, seed=episode, controlled=())
        n = probe.num_agents
        env = crowdgail.Env(CIRCLE, seed=episode, controlled=range(n), observation=policy)
        obs, _ = env.reset()
        path = [env.positions()]
        while True:
            live = ~env.reached()  # the rollout asks the policy for its running agents only, as one batch
            action = np.zeros((n, 2), np.float32)
            action[live] = policy.act(obs[live])
            obs, _, terminated, truncated, _ = env.step(action)
            path.append(env.positions())
            if terminated or truncated:
                break
        path = np.array(path)
        mine = expected["episode"] == episode
        step, agent = expected["step"][mine], expected["agent"][mine]
        np.testing.assert_array_equal(path[step, agent, 0], expected["x"][mine])
        np.testing.assert_array_equal(path[step, agent, 1], expected["y"][mine])


def test_policy_act_shapes_and_sampling():
    policy = crowdgail.load_policy(MODELS / "memorygail", seed=4)
    obs = np.random.default_rng(0).normal(size=(3, policy.obs_dim)).astype(np.float32)
    a = policy.act(obs)
    assert a.shape == (3, 2) and a.dtype == np.float32
    assert np.all(np.isfinite(a))
    np.testing.assert_allclose(policy.act(obs[0]), a[0], atol=1e-6)  # a batch of 1 sums in another order
    s1 = policy.act(obs, deterministic=False)
    again = crowdgail.load_policy(MODELS / "memorygail", seed=4).act(obs, deterministic=False)
    np.testing.assert_array_equal(s1, again)
    assert not np.array_equal(s1, a)
