"""gymnasium's and EnvPool's side of benches/peers.py: CartPole-v1 steps per second on
one core with a fixed linear policy (push right when obs · w > 0), the way a Python
user would run it without pegasus. Prints one JSON line.

usage: gymnasium_rollouts.py gymnasium EPISODES w1,w2,w3,w4
       gymnasium_rollouts.py envpool ENVS STEPS w1,w2,w3,w4
"""
import json
import sys
import time

import numpy as np


def gymnasium_rate(episodes, w):
    import gymnasium as gym

    env = gym.make("CartPole-v1")
    steps = 0
    start = time.perf_counter()
    for seed in range(episodes):
        obs, _ = env.reset(seed=seed)
        while True:
            obs, _, terminated, truncated, _ = env.step(int(obs @ w > 0.0))
            steps += 1
            if terminated or truncated:
                break
    return steps / (time.perf_counter() - start)


def envpool_rate(envs, total, w):
    import envpool

    pool = envpool.make("CartPole-v1", env_type="gymnasium", num_envs=envs, num_threads=1,
                        seed=0)
    obs, _ = pool.reset()
    w = w.astype(np.float32)
    steps = 0
    start = time.perf_counter()
    while steps < total:
        obs, *_ = pool.step((obs @ w > 0).astype(np.int32))
        steps += envs
    return steps / (time.perf_counter() - start)


def main():
    runner, count = sys.argv[1], int(sys.argv[2])
    w = np.array([float(x) for x in sys.argv[-1].split(",")])
    if runner == "gymnasium":
        rate = gymnasium_rate(count, w)
    else:
        rate = envpool_rate(count, int(sys.argv[3]), w)
    print(json.dumps({"runner": runner, "steps_per_second": rate}))


if __name__ == "__main__":
    main()
