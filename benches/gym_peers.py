"""The peers of the gym throughput bench (``cargo bench --bench gym_workers_speed``): the same
episodes as the farm's batch, run by gymnasium's ``AsyncVectorEnv`` and by a
``multiprocessing.Pool`` over episodes, each with the given number of processes.

Reads one JSON object on stdin, ``{"env", "thetas": [[...]], "seeds": [...],
"horizon", "processes", "repeats"}``, and prints ``{"async_vector_env": [seconds...],
"async_vector_env_wide": [...], "pool": [...]}``: for each repeat of the whole work,
its wall time and the steps it simulated (the vector env once, at 1 and 4
sub-environments per process slot). The policy is the linear one with an offset, clipped to
the action box (a continuous-action environment).
"""

import json
import multiprocessing
import sys
import time

import gymnasium
import numpy as np

_env = None


def _act(theta, observation, low, high):
    w, b = theta[:-1], theta[-1]
    return np.clip(np.dot(w, observation) + b, low, high)


def _episode(job):
    """One episode of θ from ``reset(seed)``: its steps (a Pool task)."""
    global _env
    env_id, theta, seed, horizon = job
    if _env is None:
        _env = gymnasium.make(env_id)
    space = _env.action_space
    observation, _ = _env.reset(seed=seed)
    theta = np.asarray(theta)
    steps = 0
    while steps < horizon:
        action = np.asarray([_act(theta, observation, space.low[0], space.high[0])], space.dtype)
        observation, _, terminated, truncated, _ = _env.step(action)
        steps += 1
        if terminated or truncated:
            break
    return steps


def pool(work, processes):
    jobs = [(work["env"], t, s, work["horizon"]) for t in work["thetas"] for s in work["seeds"]]
    with multiprocessing.Pool(processes) as workers:
        workers.map(_episode, jobs[:processes])  # start-up and imports, untimed
        started = time.perf_counter()
        steps = sum(workers.map(_episode, jobs, chunksize=1))
        return time.perf_counter() - started, steps


def async_vector_env(work, processes):
    """Episodes in lockstep, ``processes`` at a time, one sub-environment each; a
    finished sub-environment waits for the others (the batch's episodes all run to
    the horizon with a balancing policy, so none waits long)."""
    envs = gymnasium.vector.AsyncVectorEnv(
        [lambda: gymnasium.make(work["env"]) for _ in range(processes)],
        autoreset_mode=gymnasium.vector.AutoresetMode.DISABLED,
    )
    space = envs.single_action_space
    jobs = [(np.asarray(t), s) for t in work["thetas"] for s in work["seeds"]]
    envs.reset(seed=[s for _, s in jobs[:processes]])  # start-up, untimed
    started = time.perf_counter()
    steps = 0
    for at in range(0, len(jobs), processes):
        group = jobs[at : at + processes]
        group += [group[-1]] * (processes - len(group))
        observations, _ = envs.reset(seed=[s for _, s in group])
        alive = np.ones(processes, dtype=bool)
        for _ in range(work["horizon"]):
            actions = np.stack(
                [[_act(t, o, space.low[0], space.high[0])] for (t, _), o in zip(group, observations)]
            ).astype(space.dtype)
            observations, _, terminated, truncated, _ = envs.step(actions)
            steps += int(alive.sum())
            alive &= ~(terminated | truncated)
            if not alive.any():
                break
    seconds = time.perf_counter() - started
    envs.close()
    return seconds, steps


def main():
    work = json.load(sys.stdin)
    processes = work["processes"]
    result = {"async_vector_env": [], "async_vector_env_wide": [], "pool": []}
    for _ in range(work["repeats"]):
        result["pool"].append(pool(work, processes))
    # AsyncVectorEnv pays a round trip per step: once with one sub-environment per
    # core, once with 4 per core, which spreads each round trip over more steps.
    result["async_vector_env"].append(async_vector_env(work, processes))
    result["async_vector_env_wide"].append(async_vector_env(work, 4 * processes))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
