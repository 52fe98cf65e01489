"""crowdgail from Python: the C++ simulator, its audit and trained policies (docs/python.md).

    env = crowdgail.Env("scenes/crowdnav_circle_crossing.toml", observation="crowdnav")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.zeros((1, 2), np.float32))

Env follows Gymnasium's Env API without depending on Gymnasium (it registers itself as
"crowdgail/Env-v0" when gymnasium is importable); ParallelEnv follows PettingZoo's parallel
API; VecEnv steps many episodes in C++ threads.
"""

import numpy as np

from . import _core
from ._core import InputError, audit, load_policy
from .spaces import Box

__all__ = ["Env", "VecEnv", "ParallelEnv", "InputError", "audit", "read_trajectories", "load_policy", "Box"]


def _obs_space(shape):
    return Box(-np.inf, np.inf, tuple(shape), np.float32)


class Env(_core.Env):
    """One episode at a time, Gymnasium's Env API.

    Env(scene_path, *, seed=0, controlled=(0,), observation="memorygail", audit=True,
        comfort=None, expert="")

    controlled: agent ids driven by step()'s actions, in order; () lets the scene's own
      controllers drive everyone (step(None)).
    observation: "memorygail" or "crowdgail" (the learner's layouts, learning/observation.h),
      "crowdnav" (CrowdNav's joint state and reward), or a policy from load_policy() (its own
      layout).
    Episodes are the scene's seeds: the first reset() runs episode `seed`, each later one the
    next seed, as `crowdgail expert --seed S --episodes N` does; reset(seed=k) runs episode k.
    """

    metadata = {"render_modes": []}
    render_mode = None
    reward_range = (-np.inf, np.inf)

    def __init__(self, scene_path, *, seed=0, controlled=(0,), observation="memorygail", audit=True, comfort=None,
                 expert=""):
        super().__init__(str(scene_path), seed=seed, controlled=list(controlled), observation=observation,
                         audit=audit, comfort=comfort, expert=expert)
        n = len(self.controlled)
        self.observation_space = _obs_space((n, *self.obs_shape))
        self.action_space = Box(-1.0, 1.0, (n, 2), np.float32)

    def reset(self, *, seed=None, options=None):
        return super().reset(seed=seed)

    def render(self):
        return None

    def close(self):
        pass

    @property
    def unwrapped(self):
        return self


def read_trajectories(path):
    """A trajectory CSV (crowdgail expert --out, rollout --out, import) as a pandas DataFrame
    when pandas is importable, else a dict of numpy arrays by column."""
    columns = _core._read_trajectories(str(path))
    try:
        import pandas
    except ImportError:
        return columns
    return pandas.DataFrame(columns)


from .vector import ParallelEnv, VecEnv  # noqa: E402  (after Env, which they build on)

try:  # Gymnasium is not in Debian 12; register only where it is installed.
    import gymnasium as _gymnasium

    _gymnasium.register(id="crowdgail/Env-v0", entry_point="crowdgail:Env")
except ImportError:
    pass
