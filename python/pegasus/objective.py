"""``Objective``: V̂(θ) on fixed scenarios, for Python optimizers."""

import json
import sys

import numpy as np

from . import _native


class Objective:
    """The average payoff V̂(θ) of a policy class on ``scenarios`` fixed scenarios of
    ``seed``: a deterministic function of θ, computed by pegasus in this process
    (``backend="inproc"``, ``workers`` threads) or on a farm of ``workers`` processes
    that stays up until ``close()`` (or the end of a ``with`` block).

    >>> with Objective(env="lqg", scenarios=100, seed=1, horizon=400) as obj:
    ...     value = obj(np.zeros(obj.dim))

    ``obj(theta)`` and ``obj.batch(thetas)`` give the bits ``pegasus eval`` gives for the
    same policy. pegasus maximizes payoffs; to minimize, use ``-obj(theta)``.
    """

    def __init__(
        self,
        env,
        scenarios,
        seed,
        backend="inproc",
        workers=1,
        env_config=None,
        policy_kind="linear",
        horizon=None,
        bias=None,
        hidden=(),
        discount=1.0,
        noise_memory_mib=512,
        python=None,
    ):
        if env_config is not None and not isinstance(env_config, dict):
            raise ValueError("env_config must be a dict of the environment's parameters")
        self._native = _native.Objective(
            str(env),
            _count("scenarios", scenarios),
            _seed(seed),
            str(backend),
            _count("workers", workers),
            None if env_config is None else json.dumps(env_config),
            str(policy_kind),
            bias,
            [_count("hidden", h) for h in hidden],
            None if horizon is None else _count("horizon", horizon),
            float(discount),
            _count("noise_memory_mib", noise_memory_mib, zero=True),
            python or sys.executable,
            sys.executable,
            ["-m", "pegasus.farm_worker"],
        )

    @property
    def dim(self):
        """Parameters per candidate."""
        return self._native.dim

    @property
    def start(self):
        """Where pegasus's own optimizers start: zeros (an mlp's hidden weights seeded)."""
        return np.asarray(self._native.start)

    @property
    def backend(self):
        """``"inproc"`` or ``"farm"``."""
        return self._native.backend

    @property
    def last_steps(self):
        """Steps the last batch simulated."""
        return self._native.last_steps

    @property
    def spec(self):
        """The task spec (what ``task.json`` of a run holds), as a dict."""
        return json.loads(self._native.spec_json)

    def __call__(self, theta):
        """V̂(θ) on the training scenarios."""
        return float(self.batch(np.asarray(theta, dtype=np.float64).reshape(1, -1))[0])

    def batch(self, thetas):
        """V̂ of each row of the K × dim array ``thetas``, as an array of K values."""
        thetas = self._rows(thetas)
        return np.asarray(self._native.batch(thetas.reshape(-1)), dtype=np.float64)

    def evaluate(self, theta, heldout=True, payoffs=False):
        """``{"mean", "standard_error", "payoffs"}`` of θ on the held-out (or training)
        scenarios of the seed, with every scenario's payoff if asked for."""
        mean, error, each = self._native.evaluate(self._theta(theta), heldout, payoffs)
        result = {"mean": mean, "standard_error": error}
        if payoffs:
            result["payoffs"] = np.asarray(each)
        return result

    def policy_file(self, theta, path):
        """Writes θ as a policy file for ``pegasus eval --policy``."""
        self._native.policy_file(self._theta(theta), str(path))

    def close(self):
        """Stops the farm's workers and removes its shared memory."""
        self._native.close()

    @property
    def closed(self):
        return self._native.closed

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def _theta(self, theta):
        theta = np.ascontiguousarray(theta, dtype=np.float64)
        if theta.shape != (self.dim,):
            raise ValueError(f"θ must have shape ({self.dim},), not {theta.shape}")
        return theta

    def _rows(self, thetas):
        thetas = np.ascontiguousarray(thetas, dtype=np.float64)
        if thetas.ndim != 2 or thetas.shape[1] != self.dim or thetas.shape[0] == 0:
            raise ValueError(
                f"thetas must have shape (K, {self.dim}) with K ≥ 1, not {thetas.shape}"
            )
        return thetas


def _count(name, value, zero=False):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, not {value!r}")
    if value < (0 if zero else 1):
        raise ValueError(f"{name} must be at least {0 if zero else 1}, not {value}")
    return int(value)


def _seed(value):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value < 2**64:
        raise ValueError(f"seed must be an integer in [0, 2⁶⁴), not {value!r}")
    return int(value)
