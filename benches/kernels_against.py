#!/usr/bin/env python3
"""Two builds' payoff kernels, measured in one run: `pegasus bench --kernels --json` of
OLD and NEW in alternating rounds (each first in turn), so that the machine's drift
between rounds cancels in each round's ratio. Prints, per environment, both builds'
median scalar and widest-lanes rates (M steps/s) and the median of the rounds' ratios.

usage: benches/kernels_against.py OLD_BIN NEW_BIN [--rounds N] [--candidates K] [ENV ...]
Build the old commit into a target dir of its own first, for example:
    git worktree add ../old COMMIT && cargo build --release --manifest-path ../old/Cargo.toml --target-dir ../old-target
"""
import argparse, json, statistics, subprocess, sys


def rates(binary, env, candidates):
    """{"scalar": rate, "lanes": (isa, rate)} from one `bench --kernels` of `env`."""
    command = [binary, "bench", "--kernels", "--env", env, "--candidates", str(candidates),
               "--repeats", "3", "--json"]
    rows = json.loads(subprocess.run(command, check=True, capture_output=True, text=True).stdout)
    # Rows come narrowest instruction set first: the last is the widest.
    lanes = [r for r in rows if r["kernel"] == "lanes"]
    widest = lanes[-1] if lanes else None
    scalar = next(r for r in rows if r["kernel"] == "scalar")
    return {"scalar": scalar["steps_per_second"],
            "lanes": (widest["isa"], widest["steps_per_second"]) if widest else (None, None)}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old")
    parser.add_argument("new")
    parser.add_argument("envs", nargs="*")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--candidates", type=int, default=16)
    args = parser.parse_intermixed_args()
    envs = args.envs or ["cartpole", "pendulum", "mountaincar-continuous", "acrobot", "lqg",
                         "helicopter-hover", "bicycle"]
    # Each environment's two builds back to back, each first in turn: the pair sees
    # the same machine.
    rounds = []
    for r in range(args.rounds):
        measured = {"old": {}, "new": {}}
        for e, env in enumerate(envs):
            order = [("old", args.old), ("new", args.new)]
            if (r + e) % 2:
                order.reverse()
            for name, binary in order:
                measured[name][env] = rates(binary, env, args.candidates)
        rounds.append(measured)
        print(f"round {r + 1}/{args.rounds} done", file=sys.stderr)
    print(f"K = {args.candidates}, {args.rounds} rounds, medians; M steps/s on one core")
    print(f"{'env':24} {'kernel':8} {'old isa':8} {'old':>8} {'new isa':8} {'new':>8} {'new/old':>8}")
    for env in envs:
        for kernel in ["scalar", "lanes"]:
            def pick(build, m):
                value = m[build][env][kernel]
                return value if kernel == "scalar" else value[1]
            isa = lambda build: "scalar" if kernel == "scalar" else rounds[0][build][env]["lanes"][0]
            old = [pick("old", m) for m in rounds]
            new = [pick("new", m) for m in rounds]
            if None in old or None in new:
                print(f"{env:24} {kernel:8} {isa('old') or '-':8} {'-':>8} {isa('new') or '-':8} "
                      f"{statistics.median(new) / 1e6 if None not in new else float('nan'):8.2f} {'-':>8}")
                continue
            ratio = statistics.median(n / o for n, o in zip(new, old))
            print(f"{env:24} {kernel:8} {isa('old'):8} {statistics.median(old) / 1e6:8.2f} "
                  f"{isa('new'):8} {statistics.median(new) / 1e6:8.2f} {ratio:8.3f}")


if __name__ == "__main__":
    main()
