#!/usr/bin/env python3
"""bench/python.py: the Python module's throughput, one JSON object per line like bench/sim.

  PYTHONPATH=build/python python3 bench/python.py [--quick] [--repeat K]

Cases (scenes/crowdnav_circle_crossing.toml: CrowdNav's robot + 5 humans, 6 agents):
  env_step_6    Env.step from a Python loop, the robot driven straight at its goal, CrowdNav's
                observation and reward, audit on; resets included (CrowdNav's gym env: 6,728
                steps/s on this machine kind, issue 17).
  vec_env_64    VecEnv with 64 environments on 2 threads (and on 1, for the scaling), everyone
                driven by the scene's ORCA (controlled=()), auto-reset, audit on and off;
                agent-steps = 6 per environment step.
The machine is shared: each line carries the 1-minute load average and both the wall-clock
rate and the rate per CPU-second of this process (for the 2-thread case, x2 is what two idle
cores would give). Compare ratios measured in one run, never absolute numbers across runs.
"""

import argparse
import json
import os
import pathlib
import resource
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "build" / "python"))
import crowdgail  # noqa: E402

SCENE = ROOT / "scenes" / "crowdnav_circle_crossing.toml"


def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def emit(case, metric, value, unit, **extra):
    print(json.dumps({"bench": "python", "case": case, "metric": metric, "value": round(value, 1), "unit": unit,
                      "load": round(os.getloadavg()[0], 2), **extra}), flush=True)


def env_step(calls):
    env = crowdgail.Env(SCENE, observation="crowdnav")
    env.reset(seed=1000)
    action = np.array([[0.0, 1.0]], np.float32)
    wall, c = time.perf_counter(), cpu()
    for _ in range(calls):
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            env.reset()
    wall, c = time.perf_counter() - wall, cpu() - c
    emit("env_step_6", "calls_per_s", calls / wall, "calls/s", agents=6, audit=True)
    emit("env_step_6", "calls_per_cpu_s", calls / c, "calls/cpu-s", agents=6, audit=True)


def vec_env(steps, num_envs=64, threads=2, audit=True):
    env = crowdgail.VecEnv(SCENE, num_envs, threads=threads, controlled=(), observation="crowdnav", audit=audit)
    env.reset(seed=1000)
    wall, c = time.perf_counter(), cpu()
    for _ in range(steps):
        env.step(None)
    wall, c = time.perf_counter() - wall, cpu() - c
    agent_steps = steps * num_envs * 6
    case = f"vec_env_{num_envs}"
    emit(case, "agent_steps_per_s", agent_steps / wall, "agent-steps/s", threads=threads, audit=audit)
    emit(case, "agent_steps_per_cpu_s", agent_steps / c, "agent-steps/cpu-s", threads=threads, audit=audit)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer calls, for a smoke test")
    parser.add_argument("--repeat", type=int, default=3, help="repetitions of each case (default 3)")
    args = parser.parse_args()
    scale = 0.05 if args.quick else 1.0
    for _ in range(args.repeat):
        env_step(int(200000 * scale))
        vec_env(int(2000 * scale))
        vec_env(int(2000 * scale), threads=1)
        vec_env(int(2000 * scale), audit=False)


if __name__ == "__main__":
    main()
