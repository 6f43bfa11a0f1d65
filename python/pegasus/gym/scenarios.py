"""Scenario seeds: scenario i of a scenario set is ``env.reset(seed=s_i)``.

``s_i`` is number 0 of the scenario's environment stream, exactly as pegasus draws it
(``ScenarioSet::reset_seed`` in ``crates/core/src/scenario.rs``): ChaCha8 keyed by the
set's seed, on the stream whose id holds the split (bit 63), the channel (bit 62, 0 for
the environment) and the scenario index (bits 0-61). All further randomness of the
episode comes from the ``np_random`` that this reset seeds, so a policy's payoff on a
scenario is one deterministic number.
"""

_MASK = 0xFFFFFFFF
_SIGMA = (0x61707865, 0x3320646E, 0x79622D32, 0x6B206574)  # "expand 32-byte k"
_KEY_TAIL = b"pegasus-scenario-stream!"
_HELDOUT_BIT = 1 << 63


def _quarter(s, a, b, c, d):
    s[a] = (s[a] + s[b]) & _MASK
    x = s[d] ^ s[a]
    s[d] = ((x << 16) | (x >> 16)) & _MASK
    s[c] = (s[c] + s[d]) & _MASK
    x = s[b] ^ s[c]
    s[b] = ((x << 12) | (x >> 20)) & _MASK
    s[a] = (s[a] + s[b]) & _MASK
    x = s[d] ^ s[a]
    s[d] = ((x << 8) | (x >> 24)) & _MASK
    s[c] = (s[c] + s[d]) & _MASK
    x = s[b] ^ s[c]
    s[b] = ((x << 7) | (x >> 25)) & _MASK


def _chacha8_block(key_words, counter, stream):
    """The 16 output words of ChaCha8 block ``counter`` of ``stream``."""
    start = list(_SIGMA) + list(key_words) + [
        counter & _MASK,
        counter >> 32,
        stream & _MASK,
        stream >> 32,
    ]
    s = list(start)
    for _ in range(4):  # 8 rounds: 4 double rounds
        _quarter(s, 0, 4, 8, 12)
        _quarter(s, 1, 5, 9, 13)
        _quarter(s, 2, 6, 10, 14)
        _quarter(s, 3, 7, 11, 15)
        _quarter(s, 0, 5, 10, 15)
        _quarter(s, 1, 6, 11, 12)
        _quarter(s, 2, 7, 8, 13)
        _quarter(s, 3, 4, 9, 14)
    return [(x + y) & _MASK for x, y in zip(s, start)]


def reset_seed(seed, heldout, index):
    """The ``reset(seed=...)`` of scenario ``index`` of the set (``seed``, split)."""
    key = seed.to_bytes(8, "little") + _KEY_TAIL
    key_words = [int.from_bytes(key[4 * i : 4 * i + 4], "little") for i in range(8)]
    stream = (_HELDOUT_BIT if heldout else 0) | index
    words = _chacha8_block(key_words, 0, stream)
    return words[0] | (words[1] << 32)
