"""The Python module: ``pegasus.Objective`` against the command line, pycma, Nevergrad
and scipy, and its behaviour under Ctrl-C and SIGKILL.

Run by scripts/test after the cargo tests (``python -m pytest tests/python``), with
``PEGASUS_BIN`` naming the ``pegasus`` binary those built.
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from pegasus import FarmError, Objective

PEGASUS = os.environ.get("PEGASUS_BIN", "target/debug/pegasus")


def pegasus_json(*args):
    out = subprocess.run([PEGASUS, *args], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def cpu_ticks(pid):
    """User and system time of `pid` in clock ticks (0 once it is gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return 0
    return int(fields[11]) + int(fields[12])


def children(pid):
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] not in ("Z", "X"):
            found.append(int(entry))
    return found


def leftovers(pid):
    tag = f"pgf{pid}x"
    return [n for n in os.listdir("/dev/shm") if n.startswith(tag)]


@pytest.mark.parametrize("backend", ["inproc", "farm"])
def test_a_call_is_pegasus_eval_bit_for_bit(tmp_path, backend):
    theta = np.array([-1.3, 0.4, -0.7, 0.05])
    with Objective(env="pendulum", scenarios=16, seed=3, backend=backend, workers=2) as obj:
        assert obj.dim == 4
        value = obj(theta)
        policy = tmp_path / "p.json"
        obj.policy_file(theta, policy)
        held = obj.evaluate(theta, heldout=True, payoffs=True)
    for heldout, ours in [(False, value), (True, held["mean"])]:
        args = ["eval", "--env", "pendulum", "--policy", str(policy), "--scenarios", "16",
                "--seed", "3", "--json"] + (["--heldout"] if heldout else [])
        theirs = pegasus_json(*args)["objective"]
        assert ours.hex() == float(theirs).hex(), (heldout, ours, theirs)
    assert len(held["payoffs"]) == 16
    assert held["standard_error"] > 0


def test_a_batch_is_its_single_calls():
    rng = np.random.default_rng(7)
    with Objective(env="cartpole", scenarios=32, seed=1, backend="farm", workers=2) as obj:
        thetas = rng.normal(size=(6, obj.dim))
        values = obj.batch(thetas)
        singles = [obj(t) for t in thetas]
    assert values.shape == (6,)
    assert [v.hex() for v in values] == [s.hex() for s in singles]


def test_pycma_reaches_the_rust_cmaes_on_the_double_integrator(tmp_path):
    cma = pytest.importorskip("cma")
    rust = pegasus_json("train", "--env", "lqg", "--optimizer", "cmaes", "--scenarios", "100",
                        "--seed", "1", "--horizon", "400", "--out", str(tmp_path / "run"),
                        "--json")["objective"]
    with Objective(env="lqg", scenarios=100, seed=1, horizon=400) as obj:
        es = cma.CMAEvolutionStrategy(np.zeros(obj.dim), 1.0, {"seed": 1, "verbose": -9})
        while not es.stop():
            candidates = es.ask()
            es.tell(candidates, list(-obj.batch(np.array(candidates))))
        best = -es.result.fbest
    assert best >= rust - 1e-6 * abs(rust), (best, rust)


def test_nevergrad_improves_the_pendulum():
    ng = pytest.importorskip("nevergrad")
    with Objective(env="pendulum", scenarios=8, seed=2) as obj:
        start = obj(obj.start)
        optimizer = ng.optimizers.OnePlusOne(parametrization=obj.dim, budget=60)
        recommendation = optimizer.minimize(lambda theta: -obj(theta))
        assert obj(recommendation.value) > start


def test_scipy_nelder_mead_improves_the_lqg_gain():
    optimize = pytest.importorskip("scipy.optimize")
    with Objective(env="lqg", scenarios=20, seed=1) as obj:
        start = obj(np.zeros(obj.dim))
        result = optimize.minimize(lambda k: -obj(k), np.zeros(obj.dim), method="Nelder-Mead",
                                   options={"maxfev": 80})
        assert -result.fun > start


def test_bad_arguments_are_value_errors_and_farm_faults_farm_errors():
    with pytest.raises(ValueError, match="unknown environment `cartpol`"):
        Objective(env="cartpol", scenarios=4, seed=1)
    with pytest.raises(ValueError, match="scenarios must be at least 1"):
        Objective(env="cartpole", scenarios=0, seed=1)
    with pytest.raises(ValueError, match="backend"):
        Objective(env="cartpole", scenarios=4, seed=1, backend="cloud")
    with pytest.raises(FarmError, match="at most 256 farm workers"):
        Objective(env="cartpole", scenarios=4, seed=1, backend="farm", workers=300)
    with Objective(env="cartpole", scenarios=4, seed=1) as obj:
        with pytest.raises(ValueError, match="shape"):
            obj.batch(np.zeros((2, obj.dim + 1)))
    with pytest.raises(ValueError, match="closed"):
        obj(np.zeros(obj.dim))


LONG_BATCH = """
    import sys, numpy as np
    from pegasus import Objective
    obj = Objective(env="cartpole", scenarios=2_000_000, seed=1, backend="farm", workers=2,
                    noise_memory_mib=0)
    print("ready", flush=True)
    try:
        obj.batch(np.tile([0.0, 0.0, 1.0, 0.1, 0.0], (4, 1)))
    except KeyboardInterrupt:
        print("interrupted", flush=True)
    small = Objective(env="cartpole", scenarios=2_000_000, seed=1, noise_memory_mib=0)
    print("usable", obj(np.zeros(5)) == small(np.zeros(5)), flush=True)
    obj.close()
"""


def start_long_batch():
    child = subprocess.Popen([sys.executable, "-c", textwrap.dedent(LONG_BATCH)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "ready"
    workers = children(child.pid)
    assert len(workers) == 2, workers
    # The batch is under way once its workers compute: an idle worker blocks, so CPU
    # time that grows by a tenth of a second is the batch's (it takes minutes).
    start = sum(cpu_ticks(w) for w in workers)
    deadline = time.monotonic() + 60.0
    while sum(cpu_ticks(w) for w in workers) < start + os.sysconf("SC_CLK_TCK") // 10:
        assert time.monotonic() < deadline, "the batch did not start"
        time.sleep(0.01)
    return child, workers


def test_ctrl_c_interrupts_a_batch_and_leaves_the_farm_usable():
    child, workers = start_long_batch()
    child.send_signal(signal.SIGINT)
    out, err = child.communicate(timeout=30)
    assert child.returncode == 0, err
    assert out.split("\n")[:2] == ["interrupted", "usable True"], (out, err)
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.02)
    assert not any(_alive(w) for w in workers), "workers outlived close()"
    assert leftovers(child.pid) == []


def test_a_python_process_killed_mid_batch_leaves_no_workers_and_the_next_start_cleans_up():
    child, workers = start_long_batch()
    child.kill()
    child.wait()
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.02)
    assert not any(_alive(w) for w in workers), "workers outlived the Python process by 2 s"
    Objective(env="cartpole", scenarios=4, seed=1, backend="farm", workers=1).close()
    assert leftovers(child.pid) == []


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except OSError:
        return False


def test_a_gym_environment_runs_on_its_python_workers_as_from_the_command_line(tmp_path):
    pytest.importorskip("gymnasium")
    theta = np.array([0.1, 0.3, 1.0, 0.2, 0.02])
    with Objective(env="gym:CartPole-v1", scenarios=5, seed=3, backend="farm", workers=2) as obj:
        value = obj(theta)
        obj.policy_file(theta, tmp_path / "p.json")
        with pytest.raises(ValueError, match="Python workers"):
            obj.evaluate(theta, payoffs=True)
    theirs = pegasus_json("eval", "--env", "gym:CartPole-v1", "--policy", str(tmp_path / "p.json"),
                          "--scenarios", "5", "--seed", "3", "--backend", "farm", "--workers", "1",
                          "--python", sys.executable, "--json")["objective"]
    assert value.hex() == float(theirs).hex()
