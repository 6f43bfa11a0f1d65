#!/usr/bin/env python3
"""pegasus against the peers a user would pick, on one core, in one run.

For each environment, round by round: `pegasus bench --kernels` (K = 16 candidates ×
256 scenarios, noise drawn once per batch) and gymnax (JAX jit + vmap + scan over the
same K × 256, `peers/gymnax_rollouts.py`), both pinned to core 0, each first in turn.
Each round gives a ratio; the table prints the median. CartPole also gets gymnasium
(serial) and EnvPool (one thread), the README's other peers.

The policies: cartpole's balancing one (episodes run their 500 steps), zeros elsewhere
(pendulum, mountain car and acrobot then run their whole horizon in both). pegasus
counts the steps its episodes really take; gymnax resets ended episodes and steps
K·M·T times. gymnax computes in float32 and draws no disturbance per step; pegasus
computes in float64 (mountain car emulates gymnasium's float32) and draws one.

Makes its Python environments under target/peers on first use (network needed once).
usage: benches/peers.py [--rounds N] [--pegasus BIN] [ENV ...]
"""
import argparse, json, os, statistics, subprocess, sys

HERE = os.path.dirname(os.path.abspath(__file__))
VENVS = "target/peers"
# cartpole's balancing policy (pegasus_envs::BALANCING_POLICY without its offset)
BALANCING = "0.0422,0.8385,1.0983,4.1189"
# pegasus id -> (gymnax id, steps per episode, gymnax weights)
ENVS = {
    "cartpole": ("CartPole-v1", 500, BALANCING),
    "pendulum": ("Pendulum-v1", 200, None),
    "mountaincar-continuous": ("MountainCarContinuous-v0", 999, None),
    "acrobot": ("Acrobot-v1", 500, None),
}
VENV_PACKAGES = {
    "jax": ["jax[cpu]", "gymnax"],
    "gym": ["numpy", "gymnasium==1.4.0"],
    "envpool": ["numpy<2", "envpool==1.2.5", "gymnasium==1.4.0"],
}


def python_of(venv):
    path = os.path.join(VENVS, venv, "bin", "python")
    if not os.path.exists(path):
        print(f"making {path} ...", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "venv", os.path.join(VENVS, venv)], check=True)
        subprocess.run([path, "-m", "pip", "install", "-q", *VENV_PACKAGES[venv]], check=True)
    return path


def pinned(command):
    out = subprocess.run(["taskset", "-c", "0", *command], check=True, capture_output=True,
                         text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def pegasus_rates(binary, env):
    """{isa: steps/s} of the lanes kernels, and the scalar kernel's."""
    rows = pinned([binary, "bench", "--kernels", "--env", env, "--repeats", "3", "--json"])
    return {row["isa"]: row["steps_per_second"] for row in rows}


def gymnax_rate(env):
    name, steps, weights = ENVS[env]
    command = [python_of("jax"), os.path.join(HERE, "peers", "gymnax_rollouts.py"), name,
               "16", "256", str(steps), "3"]
    return pinned(command + ([weights] if weights else []))["steps_per_second"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("envs", nargs="*", default=list(ENVS))
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--pegasus", default="target/release/pegasus")
    args = parser.parse_args()
    unknown = [e for e in args.envs if e not in ENVS]
    if unknown:
        sys.exit(f"error: no peer for {', '.join(unknown)} (known: {', '.join(ENVS)})")
    rates = {env: {"gymnax": []} for env in args.envs}
    for r in range(args.rounds):
        for env in args.envs:
            measures = [lambda: rates[env]["gymnax"].append(gymnax_rate(env)),
                        lambda: [rates[env].setdefault(isa, []).append(rate)
                                 for isa, rate in pegasus_rates(args.pegasus, env).items()]]
            for measure in measures if r % 2 == 0 else reversed(measures):
                measure()
            print(f"round {r + 1}/{args.rounds}: {env} done", file=sys.stderr)
    isas = [isa for isa in ("scalar", "avx2", "avx512") if isa in rates[args.envs[0]]]
    print(f"one core (taskset -c 0), K = 16 × 256 scenarios, median of {args.rounds} rounds, "
          "M steps/s; ratio = the median of the rounds' pegasus / gymnax")
    head = "| environment | " + " | ".join(f"pegasus {i}" for i in isas) + " | gymnax | "
    print(head + " | ".join(f"{i} / gymnax" for i in isas) + " |")
    print("|---" * (2 * len(isas) + 2) + "|")
    for env in args.envs:
        g = rates[env]["gymnax"]
        cells = [f"{statistics.median(rates[env][i]) / 1e6:.1f}" for i in isas]
        ratios = [f"{statistics.median(p / q for p, q in zip(rates[env][i], g)):.2f}×"
                  for i in isas]
        print(f"| {env} | " + " | ".join(cells) + f" | {statistics.median(g) / 1e6:.1f} | "
              + " | ".join(ratios) + " |")
    if "cartpole" in args.envs:
        script = os.path.join(HERE, "peers", "gymnasium_rollouts.py")
        gym = pinned([python_of("gym"), script, "gymnasium", "200", BALANCING])
        pool = pinned([python_of("envpool"), script, "envpool", "256", "2000000", BALANCING])
        print(f"cartpole on one core: gymnasium {gym['steps_per_second'] / 1e6:.3f} M steps/s, "
              f"EnvPool (1 thread) {pool['steps_per_second'] / 1e6:.2f} M steps/s")


if __name__ == "__main__":
    main()
