"""pegasus.gym: gymnasium environments as pegasus farm workers.

``pegasus train --env gym:ID --backend farm --workers W`` starts
``python -m pegasus.gym worker ...`` W times; each joins the run over iceoryx2 shared
memory and steps its own copy of ``gymnasium.make(ID, **env_config)``. Scenario i of
a seed is ``env.reset(seed=s_i)`` (see :mod:`pegasus.gym.scenarios`), so a policy's
payoff on it is one deterministic number.
"""

__version__ = "0.1.0"
