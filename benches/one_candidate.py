#!/usr/bin/env python3
"""One candidate at a time (K = 1) against the K = 16 kernel, in one run on one core.

Each round measures, back to back on core 0, cartpole's K = 16 × 256 lanes kernel
(`pegasus bench --kernels`) and `pegasus eval` of one candidate on 200,000 scenarios
with two policies: one that balances for the whole horizon, and one whose episodes end
early, as early in training (mean payoff about 85). Prints each round's useful steps per
second and the medians of the rounds' ratios: balancing against the kernel, short
against balancing. The machine's speed drifts between rounds; a ratio within a round
does not.

usage: benches/one_candidate.py [BIN] [--rounds N] [--scenarios N]
"""
import argparse, json, os, statistics, subprocess, sys, tempfile

POLICIES = {
    "balancing": {"weights": [[0.0422, 0.8385, 1.0983, 4.1189]], "bias": [-0.1222]},
    "short": {"weights": [[0.02, -0.1, 0.2, 0.05]], "bias": [0.0]},
}


def on_core_0(command):
    return subprocess.run(["taskset", "-c", "0", *command], check=True, capture_output=True,
                          text=True).stdout


def kernel_rate(binary):
    rows = json.loads(on_core_0([binary, "bench", "--kernels", "--env", "cartpole",
                                 "--repeats", "3", "--json"]))
    return [r for r in rows if r["kernel"] == "lanes"][-1]["steps_per_second"]


def eval_rate(binary, policy, scenarios):
    out = json.loads(on_core_0([binary, "eval", "--env", "cartpole", "--policy", policy,
                                "--scenarios", str(scenarios), "--seed", "1", "--json",
                                "--progress", "none"]))
    return out["steps"] / out["seconds"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("binary", nargs="?", default="target/release/pegasus")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--scenarios", type=int, default=200_000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        files = {}
        for name, policy in POLICIES.items():
            files[name] = os.path.join(scratch, f"{name}.json")
            with open(files[name], "w") as f:
                json.dump({"kind": "linear", "input_dim": 4, "output_dim": 1,
                           "env": "cartpole", **policy}, f)
        print(f"cartpole, one core, M steps/s; K = 1 on {args.scenarios} scenarios")
        print(f"{'round':>5} {'K=16':>8} {'balancing':>10} {'short':>8} {'bal/K16':>8} {'short/bal':>10}")
        ratios = []
        for r in range(args.rounds):
            k16 = kernel_rate(args.binary)
            balancing = eval_rate(args.binary, files["balancing"], args.scenarios)
            short = eval_rate(args.binary, files["short"], args.scenarios)
            ratios.append((balancing / k16, short / balancing))
            print(f"{r + 1:>5} {k16 / 1e6:>8.1f} {balancing / 1e6:>10.1f} {short / 1e6:>8.1f} "
                  f"{balancing / k16:>8.2f} {short / balancing:>10.2f}", flush=True)
    print(f"median: balancing {statistics.median(x for x, _ in ratios):.2f}× the K = 16 kernel "
          f"(goal 0.6×), short {statistics.median(y for _, y in ratios):.2f}× balancing (goal 0.8×)")


if __name__ == "__main__":
    sys.exit(main())
