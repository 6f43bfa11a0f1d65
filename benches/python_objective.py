"""The Python module against the command line, in one run: ``pegasus.Objective``'s
per-call overhead on a tiny batch, and ``obj.batch``'s throughput against
``pegasus bench`` on the same workload.

    target/py/bin/python benches/python_objective.py   # after scripts/test (or maturin develop -r)

The workload is ``pegasus bench``'s: cartpole, 4,096 scenarios of seed 1 × 16
candidates (its balancing policy scaled by 1 + 0.001·c), horizon 500, on 2 threads
in process and on a farm of 2 workers. ``PEGASUS_BIN`` names the binary (default
``target/release/pegasus``).
"""

import json
import os
import statistics
import subprocess
import time

import numpy as np

from pegasus import Objective

PEGASUS = os.environ.get("PEGASUS_BIN", "target/release/pegasus")
BALANCING = np.array([0.0422, 0.8385, 1.0983, 4.1189, -0.1222])
REPEATS = 5
CALLS = 2000


def tiny_call_overhead(backend, workers):
    """Median seconds of ``obj(theta)`` on one scenario of one step."""
    with Objective(env="cartpole", scenarios=1, seed=1, horizon=1, backend=backend,
                   workers=workers) as obj:
        theta = np.zeros(obj.dim)
        for _ in range(100):
            obj(theta)
        times = []
        for _ in range(CALLS):
            started = time.perf_counter()
            obj(theta)
            times.append(time.perf_counter() - started)
    return statistics.median(times)


def batch_throughput(backend, workers):
    """Steps per second of ``obj.batch`` on the bench's workload, best of REPEATS."""
    thetas = np.stack([BALANCING * (1 + 0.001 * c) for c in range(16)])
    with Objective(env="cartpole", scenarios=4096, seed=1, backend=backend,
                   workers=workers) as obj:
        obj.batch(thetas)
        best = min(_timed(obj.batch, thetas) for _ in range(REPEATS))
        steps = obj.last_steps
    return steps / best


def _timed(f, *args):
    started = time.perf_counter()
    f(*args)
    return time.perf_counter() - started


def main():
    bench = json.loads(subprocess.run(
        [PEGASUS, "bench", "--farm-workers", "2", "--threads", "2", "--repeats", str(REPEATS),
         "--json"], check=True, capture_output=True, text=True).stdout)
    rates = {(r["backend"], r["workers"]): r["steps_per_second"] for r in bench["results"]}
    trips = {t["workers"]: t["median_us"] for t in bench["empty_batch_round_trip"]}
    print("per-call overhead, obj(θ) on 1 scenario × 1 step (median of 2000 calls):")
    for backend in ("inproc", "farm"):
        print(f"  {backend:<7} W = 1: {tiny_call_overhead(backend, 1) * 1e6:8.1f} µs")
    print(f"  pegasus bench's empty-batch round trip, farm W = 1: {trips[1]:.1f} µs")
    print("throughput, cartpole 4096 × 16 × 500 (best of 5), M steps/s:")
    for backend in ("inproc", "farm"):
        ours = batch_throughput(backend, 2)
        theirs = rates[(backend, 2)]
        print(f"  {backend:<7} W = 2: obj.batch {ours / 1e6:6.2f}   pegasus bench "
              f"{theirs / 1e6:6.2f}   ratio {ours / theirs:.3f}")


if __name__ == "__main__":
    main()
