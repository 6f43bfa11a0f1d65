"""The reference that decides gym payoffs in the tests: a plain serial loop over
``gymnasium.make(ID)``, no farm, no pegasus.gym. It reads one JSON object on stdin,

    {"env": "CartPole-v1", "env_config": {...} | null, "seeds": [s_0, s_1, ...],
     "theta": [...], "bias": true, "hidden": [], "horizon": H, "discount": γ}

where the seeds come from pegasus itself (``ScenarioSet::reset_seed``), and prints
every scenario's payoff, in order, as a JSON list. The policy is written out here
from its definition: z = W x (+ b), each sum in index order on Python floats, tanh
hidden layers for an mlp; two actions: 1 if z > 0; more: the first argmax; a box: z
clipped to its bounds.
"""

import json
import math
import sys

import gymnasium
import numpy as np


def affine(theta, at, x, width, bias):
    n = len(x)
    out = []
    for j in range(width):
        s = 0.0
        for i in range(n):
            s += theta[at + j * n + i] * x[i]
        out.append(s)
    at += width * n
    if bias:
        out = [v + theta[at + j] for j, v in enumerate(out)]
        at += width
    return out, at


def main():
    task = json.load(sys.stdin)
    env = gymnasium.make(task["env"], **(task.get("env_config") or {}))
    space = env.action_space
    discrete = isinstance(space, gymnasium.spaces.Discrete)
    outputs = (1 if space.n == 2 else int(space.n)) if discrete else space.shape[0]
    theta, hidden = task["theta"], task.get("hidden", [])
    payoffs = []
    for seed in task["seeds"]:
        observation, _ = env.reset(seed=seed)
        total, weight = 0.0, 1.0
        for _ in range(task["horizon"]):
            x = [float(v) for v in np.ravel(observation)]
            at = 0
            for width in hidden:
                x, at = affine(theta, at, x, width, True)
                x = [math.tanh(v) for v in x]
            z, _ = affine(theta, at, x, outputs, task["bias"] or bool(hidden))
            if discrete:
                if space.n == 2:
                    action = 1 if z[0] > 0.0 else 0
                else:
                    action = 0
                    for j in range(1, len(z)):
                        if z[j] > z[action]:
                            action = j
            else:
                lo, hi = space.low.astype(float), space.high.astype(float)
                action = np.array(
                    [min(max(v, l), h) for v, l, h in zip(z, lo, hi)], dtype=space.dtype
                )
            observation, reward, terminated, truncated, _ = env.step(action)
            total += weight * float(reward)
            weight *= task["discount"]
            if terminated or truncated:
                break
        payoffs.append(total)
    env.close()
    print(json.dumps(payoffs))


if __name__ == "__main__":
    main()
