"""pegasus: PEGASUS policy search from Python.

``Objective`` is V̂(θ), the average payoff of a policy on fixed scenarios, as a Python
callable backed by pegasus's Rust evaluators (in process, or a farm of worker
processes that stays up between calls): hand it to pycma, Nevergrad or scipy.

``pegasus.gym`` is the gymnasium farm worker that ``--env gym:ID`` starts; it needs
no compiled code, so importing this package loads the extension only when
``Objective`` is first used.
"""

from .errors import FarmError

__all__ = ["Objective", "FarmError"]


def __getattr__(name):
    if name == "Objective":
        from .objective import Objective

        return Objective
    raise AttributeError(f"module 'pegasus' has no attribute {name!r}")
