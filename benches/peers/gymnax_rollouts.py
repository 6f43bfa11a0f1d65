"""gymnax's side of benches/peers.py: K candidates × M scenarios × T steps of one
environment in one jitted call (jit + vmap over candidates and scenarios + scan over
steps, on the CPU), timed after a compile-and-warm-up call; the best of R calls.

The policy is linear, `u = obs · w` scaled by 1 + 1% per candidate, as pegasus's bench
perturbs its candidates: CartPole pushes right when u > 0, Acrobot applies torque
sign(u), the continuous tasks clip u to their action bounds. gymnax resets ended
episodes itself, so every call steps exactly K·M·T times. Prints one JSON line.

usage: gymnax_rollouts.py ENV K M T R [w1,w2,...]
"""
import json
import sys
import time

import gymnax
import jax
import jax.numpy as jnp


def main():
    name = sys.argv[1]
    candidates, scenarios, steps, repeats = (int(a) for a in sys.argv[2:6])
    env, params = gymnax.make(name)
    obs_dim = env.observation_space(params).shape[0]
    if len(sys.argv) > 6:
        w = jnp.array([float(x) for x in sys.argv[6].split(",")])
    else:
        w = jnp.zeros(obs_dim)
    thetas = w[None, :] * (1.0 + 0.01 * jnp.arange(candidates)[:, None])

    def action(theta, obs):
        u = obs @ theta
        if name == "CartPole-v1":
            return (u > 0).astype(jnp.int32)
        if name == "Acrobot-v1":
            return (1 + jnp.sign(u)).astype(jnp.int32)
        bound = 2.0 if name == "Pendulum-v1" else 1.0
        return jnp.clip(u, -bound, bound)

    def episode_return(theta, key):
        reset_key, step_key = jax.random.split(key)
        obs, state = env.reset(reset_key, params)

        def step(carry, k):
            obs, state, total = carry
            obs, state, reward = env.step(k, state, action(theta, obs), params)[:3]
            return (obs, state, total + reward), None

        carry = (obs, state, jnp.float32(0.0))
        (_, _, total), _ = jax.lax.scan(step, carry, jax.random.split(step_key, steps))
        return total

    def batch(thetas, key):
        keys = jax.random.split(key, scenarios)  # one scenario set for every candidate
        per_candidate = jax.vmap(lambda th: jax.vmap(lambda k: episode_return(th, k))(keys))
        return per_candidate(thetas).mean(axis=1)

    run = jax.jit(batch)
    key = jax.random.PRNGKey(0)
    run(thetas, key).block_until_ready()
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        values = run(thetas, key).block_until_ready()
        best = max(best, candidates * scenarios * steps / (time.perf_counter() - start))
    print(json.dumps({"env": name, "steps_per_second": best, "jax": jax.__version__,
                      "gymnax": getattr(gymnax, "__version__", "?"),
                      "mean_return": float(values.mean())}))


if __name__ == "__main__":
    main()
