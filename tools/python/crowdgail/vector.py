"""Many agents and many episodes: VecEnv (Gymnasium's vector-env API over C++ threads) and
ParallelEnv (PettingZoo's parallel API, dicts keyed by agent name)."""

import numpy as np

from . import _core
from .spaces import Box


class VecEnv(_core.VecEnv):
    """num_envs episodes stepped together in C++ threads, auto-reset as Gymnasium's vector envs.

    VecEnv(scene_path, num_envs, *, seed=0, threads=0, controlled=(0,), observation="memorygail",
           audit=True, comfort=None, expert="")

    step(actions (num_envs, len(controlled), 2)) -> obs (num_envs, len(controlled), ...),
    rewards (num_envs,) (summed over the controlled agents; info["rewards"] has each),
    terminated (num_envs,), truncated (num_envs,), info. Where an episode ended, obs holds the
    next episode's first observation and info["final_observation"] the ended one's last
    (info["_final_observation"] marks those rows). Environment i runs seeds seed + i,
    seed + i + num_envs, ...; threads=0 uses every core; results never depend on it.
    """

    metadata = {"render_modes": [], "autoreset_mode": "same-step"}
    render_mode = None

    def __init__(self, scene_path, num_envs, *, seed=0, threads=0, controlled=(0,), observation="memorygail",
                 audit=True, comfort=None, expert=""):
        super().__init__(str(scene_path), num_envs, seed=seed, threads=threads, controlled=list(controlled),
                         observation=observation, audit=audit, comfort=comfort, expert=expert)
        c = len(self.controlled)
        self.single_observation_space = Box(-np.inf, np.inf, (c, *self.obs_shape), np.float32)
        self.single_action_space = Box(-1.0, 1.0, (c, 2), np.float32)
        self.observation_space = Box(-np.inf, np.inf, (num_envs, c, *self.obs_shape), np.float32)
        self.action_space = Box(-1.0, 1.0, (num_envs, c, 2), np.float32)

    def reset(self, *, seed=None, options=None):
        return super().reset(seed=seed)

    def close(self):
        pass


class ParallelEnv:
    """PettingZoo's parallel API: every agent of a scene driven at once, by name.

    ParallelEnv(scene_path, *, seed=0, observation="crowdgail", agents=None, audit=True,
                comfort=None, expert="")

    Agents are named "<role>_<id>" ("robot_0", "human_3"). `agents` (ids) limits who is
    driven; the others follow the scene's controllers. An agent leaves `agents` once its own
    episode is over (it stopped at its goal, was removed, or the episode ended).
    """

    metadata = {"render_modes": [], "name": "crowdgail_parallel_v0", "is_parallelizable": True}
    render_mode = None

    def __init__(self, scene_path, *, seed=0, observation="crowdgail", agents=None, audit=True, comfort=None,
                 expert=""):
        probe = _core.Env(str(scene_path), seed=seed, controlled=[], observation="memorygail", audit=False,
                          expert=expert)
        ids = list(range(probe.num_agents)) if agents is None else [int(a) for a in agents]
        roles = {a["id"]: a["role"] for a in probe.agents()}
        self._ids = ids
        self.possible_agents = [f"{roles.get(i, 'agent')}_{i}" for i in ids]
        self._env = _core.Env(str(scene_path), seed=seed, controlled=ids, observation=observation, audit=audit,
                              comfort=comfort, expert=expert)
        self._obs_space = Box(-np.inf, np.inf, tuple(self._env.obs_shape), np.float32)
        self._act_space = Box(-1.0, 1.0, (2,), np.float32)
        self.agents = []
        self._actions = np.zeros((len(ids), 2), np.float32)

    def observation_space(self, agent):
        return self._obs_space

    def action_space(self, agent):
        return self._act_space

    @property
    def num_agents(self):
        return len(self.agents)

    @property
    def max_num_agents(self):
        return len(self.possible_agents)

    @property
    def unwrapped(self):
        return self

    def reset(self, seed=None, options=None):
        obs, info = self._env.reset(seed=seed)
        self.agents = list(self.possible_agents)
        return ({a: obs[k] for k, a in enumerate(self.possible_agents)},
                {a: {"episode": info["episode"]} for a in self.possible_agents})

    def step(self, actions):
        unknown = set(actions) - set(self.agents)
        if unknown:
            raise KeyError(f"actions for agents not in the episode: {sorted(unknown)}; live agents: {self.agents}")
        self._actions[:] = 0.0
        for k, a in enumerate(self.possible_agents):
            if a in actions:
                self._actions[k] = actions[a]
        obs, _, terminated, truncated, info = self._env.step(self._actions)
        live = self.agents
        index = {a: k for k, a in enumerate(self.possible_agents)}
        done = info["agent_done"]
        observations = {a: obs[index[a]] for a in live}
        rewards = {a: float(info["rewards"][index[a]]) for a in live}
        terminations = {a: bool(terminated or (done[index[a]] and not truncated)) for a in live}
        truncations = {a: bool(truncated) for a in live}
        infos = {a: {"episode": info["episode"]} for a in live}
        for name, events in (("collisions", info["collisions"]), ("comfort", info["comfort"])):
            for a in live:
                i = self._ids[index[a]]
                infos[a][name] = [e for e in events if e[2] == i or e[3] == i]
        self.agents = [a for a in live if not (terminations[a] or truncations[a])]
        return observations, rewards, terminations, truncations, infos

    def positions(self):
        return self._env.positions()

    def velocities(self):
        return self._env.velocities()

    def render(self):
        return None

    def close(self):
        pass
