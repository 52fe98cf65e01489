"""Bad input arrives as a Python exception carrying the C++ message (file:line:column for
files); no shape, dtype or NaN crashes the interpreter."""

import math

import numpy as np
import pytest

import crowdgail
from conftest import MODELS, SCENES

CIRCLE = SCENES / "circle_crossing.toml"


def test_scene_errors_name_file_line_column(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(CIRCLE.read_text().replace("time_step = 0.25", 'time_step = "fast"'))
    with pytest.raises(crowdgail.InputError) as e:
        crowdgail.Env(bad)
    assert e.value.file == str(bad) and e.value.line == 4 and e.value.column > 0
    assert str(e.value).startswith(f"{bad}:4:")
    assert isinstance(e.value, ValueError)
    with pytest.raises(crowdgail.InputError, match="missing.toml"):
        crowdgail.Env(tmp_path / "missing.toml")
    with pytest.raises(crowdgail.InputError, match="bad.toml:4:"):
        crowdgail.VecEnv(bad, 2)


def test_policy_agents_need_a_driver(tmp_path):
    scene = tmp_path / "policy.toml"
    scene.write_text(CIRCLE.read_text().replace('controller = "orca"', 'controller = "policy"'))
    with pytest.raises(crowdgail.InputError, match='agent 1 has controller "policy"'):
        crowdgail.Env(scene, controlled=(0,))
    env = crowdgail.Env(scene, controlled=(), expert="orca")  # or run them with an expert
    assert env.step(None)[0].shape == (0, 30)


@pytest.mark.parametrize("kwargs,error", [
    ({"controlled": (99,)}, ValueError), ({"controlled": (0, 0)}, ValueError), ({"controlled": (-1,)}, ValueError),
    ({"observation": "pixels"}, ValueError), ({"observation": 3}, TypeError), ({"seed": -1}, ValueError),
    ({"seed": 2**40}, ValueError), ({"expert": "teleport"}, ValueError), ({"comfort": math.nan}, ValueError),
])
def test_bad_env_arguments(kwargs, error):
    with pytest.raises(error):
        crowdgail.Env(CIRCLE, **kwargs)


@pytest.mark.parametrize("action,error", [
    (np.zeros((2, 2), np.float32), ValueError), (np.zeros(2, np.float32), ValueError),
    (np.zeros((1, 3), np.float32), ValueError), (np.array([[np.nan, 0]], np.float32), ValueError),
    (np.array([[np.inf, 0]]), ValueError), (np.array([["a", "b"]]), TypeError),
    (np.array([[1 + 1j, 0]]), TypeError), (None, TypeError), ("left", TypeError), (np.array([[True, False]]), TypeError),
])
def test_bad_actions_raise_and_leave_the_env_usable(action, error):
    env = crowdgail.Env(CIRCLE)
    env.reset(seed=0)
    with pytest.raises(error):
        env.step(action)
    assert env.step_index == 0
    env.step([[0.5, 0.0]])  # a list of float64 is converted
    env.step(np.array([[2.0, -3.0]], np.float64))  # out of [-1, 1]: clipped to the unit disc
    assert env.step_index == 2


def test_step_after_the_end_and_reset_errors():
    env = crowdgail.Env(SCENES / "crowdnav_circle_crossing.toml", observation="crowdnav")
    env.reset(seed=1000)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.array([[0.0, 1.0]], np.float32))
        done = terminated or truncated
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros((1, 2), np.float32))
    with pytest.raises(ValueError):
        env.reset(seed=-5)
    env.reset()
    env.step(np.zeros((1, 2), np.float32))


def test_vec_env_errors():
    for num_envs, threads in [(0, 0), (65537, 0), (2, -1), (2, 257)]:
        with pytest.raises(ValueError):
            crowdgail.VecEnv(CIRCLE, num_envs, threads=threads)
    env = crowdgail.VecEnv(CIRCLE, 2, threads=2)
    env.reset()
    for bad, error in [(np.zeros((2, 2), np.float32), ValueError), (np.full((2, 1, 2), np.nan, np.float32), ValueError),
                       (np.zeros((3, 1, 2)), ValueError), ("x", TypeError)]:
        with pytest.raises(error):
            env.step(bad)
    env.step(np.zeros((2, 1, 2), np.float32))


def test_policy_errors(tmp_path):
    with pytest.raises(crowdgail.InputError, match="nowhere"):
        crowdgail.load_policy(tmp_path / "nowhere")
    corrupt = tmp_path / "model.ckpt"
    corrupt.write_bytes((MODELS / "memorygail" / "model.ckpt").read_bytes()[:300])
    with pytest.raises(crowdgail.InputError, match="model.ckpt"):
        crowdgail.load_policy(tmp_path)
    policy = crowdgail.load_policy(MODELS / "memorygail")
    for bad, error in [(np.zeros(5, np.float32), ValueError), (np.zeros((2, 3, 30)), ValueError),
                       (np.full(30, np.nan), ValueError), (np.array(["x"] * 30), TypeError), (None, TypeError)]:
        with pytest.raises(error):
            policy.act(bad)
    assert policy.act(np.zeros((0, 30), np.float32)).shape == (0, 2)


def test_env_refuses_a_policy_with_speed_headroom(cli, tmp_path):
    # The env applies actions in the scene's v_pref unit; a headroom policy's unit is larger (PolicyController refuses it too).
    demos, config = tmp_path / "train.csv", tmp_path / "headroom.toml"
    cli("expert", "--scene", CIRCLE, "--episodes", 2, "--seed", 0, "--out", demos)
    config.write_text("[obs]\nspeed_headroom = 1.5\n")
    cli("train", "--algo", "memorygail", "--scene", CIRCLE, "--demos", demos, "--out", tmp_path / "m", "--steps", 200,
        "--seed", 1, "--threads", 1, "--config", config)
    policy = crowdgail.load_policy(tmp_path / "m")
    with pytest.raises(ValueError, match="speed_headroom 1.5"):
        crowdgail.Env(CIRCLE, controlled=(0,), observation=policy)
    crowdgail.Env(CIRCLE, controlled=(0,), observation=crowdgail.load_policy(MODELS / "memorygail"))


@pytest.mark.parametrize("positions,radii,obstacles", [
    (np.zeros((3, 2)), np.ones(2), None),                       # no agents axis
    (np.zeros((3, 2, 3)), np.ones(2), None),                    # 3 coordinates
    (np.zeros((3, 2, 2)), np.ones(3), None),                    # radii do not match
    (np.zeros((3, 2, 2)), np.array([0.3, -1.0]), None),         # negative radius
    (np.array([[[0.0, np.nan], [1, 1]]]), np.ones(2), None),    # half a NaN
    (np.array([[[0.0, np.inf], [1, 1]]]), np.ones(2), None),
    (np.zeros((3, 2, 2)), np.ones(2), [np.zeros((3, 3))]),      # obstacle of 3 columns
    (np.zeros((3, 2, 2)), np.ones(2), [np.array([[0, 0], [0, 1], [1, 0]])]),  # clockwise
    (np.zeros((3, 2, 2)), np.ones(2), [np.array([[0, 0], [np.nan, 1]])]),
])
def test_audit_rejects_bad_arrays(positions, radii, obstacles):
    with pytest.raises(ValueError):
        crowdgail.audit(positions, radii, obstacles=obstacles)


def test_audit_rejects_bad_types():
    with pytest.raises(TypeError):
        crowdgail.audit("positions", np.ones(2))
    with pytest.raises(TypeError):
        crowdgail.audit(np.zeros((3, 2, 2)), np.ones(2), obstacles=5)
    with pytest.raises(ValueError):
        crowdgail.audit(np.zeros((3, 2, 2)), np.ones(2), comfort=-1)


def test_bad_trajectory_file_names_line_and_column(tmp_path):
    bad = tmp_path / "t.csv"
    bad.write_text("episode,agent,step,t,x,y,vx,vy,goal_x,goal_y,radius\n0,0,0,0,1,zero,0,0,0,0,0.3\n")
    with pytest.raises(crowdgail.InputError) as e:
        crowdgail.read_trajectories(bad)
    assert (e.value.line, e.value.column) == (2, 11)
