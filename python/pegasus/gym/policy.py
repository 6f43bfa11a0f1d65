"""The policy classes a gym worker drives, with the action mapping of the Rust
policy classes (``crates/core/src/policy.rs``), in one place:

* θ holds the rows of ``W`` in order, then ``b`` if the class has an offset. An ``mlp``
  holds each layer in turn, rows of ``W_l`` then ``b_l`` (every layer has an offset),
  with ``tanh`` hidden units: ``h_l = tanh(W_l h_{l-1} + b_l)``, ``z = W_out h_L + b_out``.
* ``z`` becomes an action as in Rust: two discrete actions, ``1 if z > 0 else 0``;
  more, ``argmax z`` (the first of equal outputs); a box, ``z`` clipped to its bounds.

Every sum runs in index order on Python floats (IEEE doubles), as Rust's do, so a
policy's actions do not depend on the machine or on numpy's kernels.
"""

import math


class PolicyError(ValueError):
    """The task's policy class is not one a gym worker drives."""


class Policy:
    """A deterministic policy class: ``linear`` or ``mlp``."""

    def __init__(self, spec, observation_dim, actions):
        kind = spec.get("kind")
        if kind not in ("linear", "mlp"):
            raise PolicyError(
                f"gym workers drive linear and mlp policies, not {kind}"
            )
        hidden = list(spec.get("hidden", []))
        if kind == "mlp" and not hidden:
            raise PolicyError("an mlp policy needs hidden layers")
        self.actions = actions
        if "discrete" in actions:
            n = actions["discrete"]
            outputs = 1 if n == 2 else n
        else:
            self.low = [float(v) for v in actions["box"]["low"]]
            self.high = [float(v) for v in actions["box"]["high"]]
            outputs = len(self.low)
        self.outputs = outputs
        # Layers as (fan_in, width, has_bias, tanh).
        self.layers = []
        fan_in = observation_dim
        for width in hidden:
            self.layers.append((fan_in, width, True, True))
            fan_in = width
        self.layers.append((fan_in, outputs, kind == "mlp" or spec.get("bias", False), False))
        self.dim = sum(f * w + (w if b else 0) for f, w, b, _ in self.layers)

    def outputs_of(self, theta, x):
        """``z`` for the observation ``x`` (a list of floats)."""
        offset = 0
        for fan_in, width, bias, squash in self.layers:
            weights = offset
            offset += fan_in * width
            out = []
            for j in range(width):
                total = 0.0
                row = weights + j * fan_in
                for i in range(fan_in):
                    total += theta[row + i] * x[i]
                if bias:
                    total += theta[offset + j]
                out.append(math.tanh(total) if squash else total)
            if bias:
                offset += width
            x = out
        return x

    def act(self, theta, x):
        """The action for observation ``x``: an int, or a list of floats."""
        z = self.outputs_of(theta, x)
        if "discrete" in self.actions:
            if self.actions["discrete"] == 2:
                return 1 if z[0] > 0.0 else 0
            best = 0
            for j in range(1, len(z)):
                if z[j] > z[best]:
                    best = j
            return best
        return [
            lo if v < lo else hi if v > hi else v
            for v, lo, hi in zip(z, self.low, self.high)
        ]
