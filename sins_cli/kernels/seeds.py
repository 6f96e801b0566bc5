"""numpy's ``SeedSequence`` and ``PCG64`` in numba, number for number.

The pipeline seeds every world and every system stream from ``numpy.random.SeedSequence``
(``sins_cli.model.seeding``) and draws a world's geometry from ``Generator(PCG64(seed))``
(``sins_cli.model.world``). Building those objects costs tens of microseconds a world in
Python; these kernels compute the same words and the same doubles inside a jitted loop, so a
sequence of worlds is seeded and generated in one call. They follow numpy's own algorithms:

- ``SeedSequence``: the entropy (an integer, split into 32-bit words, least significant
  first, padded with zero words to the pool size when a spawn key follows) and the spawn key
  words are hashed into a pool of four words (``hashmix`` / ``mix``), and
  ``generate_state`` hashes the pool, cycled, into output words (two per 64-bit word,
  little-endian);
- ``PCG64``: a 128-bit LCG seeded from four 64-bit state words (``pcg64_set_seed``), with
  the XSL-RR output; ``next_double`` takes the top 53 bits of one output, as
  ``Generator.random`` and ``Generator.uniform`` do.

A 128-bit number is a (high, low) pair of uint64. Tests check every function against numpy.
"""

import numpy as np
from numba import njit

M32 = 0xFFFFFFFF
_INIT_A = 0x43B0D7E5
_MULT_A = 0x931E8875
_INIT_B = 0x8B51F9DD
_MULT_B = 0x58F38DED
_MIX_MULT_L = 0xCA01F9DD
_MIX_MULT_R = 0x4973F715
POOL_SIZE = 4

_U32 = np.uint64(32)
_LO32 = np.uint64(M32)
_MUL_HI = np.uint64(2549297995355413924)
_MUL_LO = np.uint64(4865540595714422341)
_ONE = np.uint64(1)
_SIXTY_THREE = np.uint64(63)
_FIFTY_EIGHT = np.uint64(58)
_ELEVEN = np.uint64(11)


@njit(cache=True, _nrt=False, inline="always")
def _hashmix(value, hash_const):
    """numpy's ``hashmix`` on 32-bit words held in int64: (the hashed value, the next hash constant)."""
    value = (value ^ hash_const) & M32
    hash_const = (hash_const * _MULT_A) & M32
    value = (value * hash_const) & M32
    return value ^ (value >> 16), hash_const


@njit(cache=True, _nrt=False, inline="always")
def _mix(x, y):
    result = (_MIX_MULT_L * x - _MIX_MULT_R * y) & M32
    return result ^ (result >> 16)


@njit(cache=True, _nrt=False)
def int_words(value, words, at):
    """The 32-bit words of a non-negative integer (< 2**63), least significant first, into
    ``words[at:]``; returns the index after them (0 takes one word, as numpy's does)."""
    words[at] = value & M32
    at += 1
    value >>= 32
    while value > 0:
        words[at] = value & M32
        at += 1
        value >>= 32
    return at


@njit(cache=True, _nrt=False)
def seed_pool(entropy, spawn_key, n_spawn, words, pool):
    """The pool of ``SeedSequence(entropy, spawn_key=spawn_key[:n_spawn])`` into ``pool``
    (int64[4]); ``words`` is int64 scratch of at least 2 + 2 * n_spawn + 4 entries."""
    n = int_words(entropy, words, np.int64(0))
    if n_spawn > 0:
        while n < POOL_SIZE:
            words[n] = 0
            n += 1
        for k in range(n_spawn):
            n = int_words(spawn_key[k], words, n)
    hash_const = _INIT_A
    for i in range(POOL_SIZE):
        pool[i], hash_const = _hashmix(words[i] if i < n else 0, hash_const)
    for i_src in range(POOL_SIZE):
        for i_dst in range(POOL_SIZE):
            if i_src != i_dst:
                hashed, hash_const = _hashmix(pool[i_src], hash_const)
                pool[i_dst] = _mix(pool[i_dst], hashed)
    for i_src in range(POOL_SIZE, n):
        for i_dst in range(POOL_SIZE):
            hashed, hash_const = _hashmix(words[i_src], hash_const)
            pool[i_dst] = _mix(pool[i_dst], hashed)


@njit(cache=True, _nrt=False)
def generate_words(pool, out):
    """``SeedSequence.generate_state(len(out), uint32)`` of the pool, into int64 ``out``."""
    hash_const = _INIT_B
    for i in range(out.shape[0]):
        value = (pool[i % POOL_SIZE] ^ hash_const) & M32
        hash_const = (hash_const * _MULT_B) & M32
        value = (value * hash_const) & M32
        out[i] = value ^ (value >> 16)


@njit(cache=True, _nrt=False)
def _mul_hi64(a, b):
    """The high 64 bits of the 128-bit product of two uint64."""
    a_lo = a & _LO32
    a_hi = a >> _U32
    b_lo = b & _LO32
    b_hi = b >> _U32
    p0 = a_lo * b_lo
    p1 = a_lo * b_hi
    p2 = a_hi * b_lo
    p3 = a_hi * b_hi
    mid = (p0 >> _U32) + (p1 & _LO32) + (p2 & _LO32)
    return p3 + (p1 >> _U32) + (p2 >> _U32) + (mid >> _U32)


@njit(cache=True, _nrt=False)
def pcg_step(state):
    """One step of the 128-bit LCG: ``state`` = uint64[4] (state high, state low, inc high, inc low)."""
    hi = state[0]
    lo = state[1]
    new_lo = lo * _MUL_LO
    new_hi = _mul_hi64(lo, _MUL_LO) + hi * _MUL_LO + lo * _MUL_HI
    lo2 = new_lo + state[3]
    carry = _ONE if lo2 < new_lo else np.uint64(0)
    state[0] = new_hi + state[2] + carry
    state[1] = lo2


@njit(cache=True, _nrt=False)
def pcg_seed(words, state):
    """``PCG64(SeedSequence)``'s state from the sequence's first 8 output words (``words``,
    int64, 32 bits each): ``pcg64_set_seed(seed = words 0-3, inc = words 4-7)``."""
    s_hi = np.uint64(words[0]) | (np.uint64(words[1]) << _U32)
    s_lo = np.uint64(words[2]) | (np.uint64(words[3]) << _U32)
    i_hi = np.uint64(words[4]) | (np.uint64(words[5]) << _U32)
    i_lo = np.uint64(words[6]) | (np.uint64(words[7]) << _U32)
    # inc = (initseq << 1) | 1
    state[2] = (i_hi << _ONE) | (i_lo >> _SIXTY_THREE)
    state[3] = (i_lo << _ONE) | _ONE
    state[0] = np.uint64(0)
    state[1] = np.uint64(0)
    pcg_step(state)
    lo = state[1] + s_lo
    carry = _ONE if lo < s_lo else np.uint64(0)
    state[0] = state[0] + s_hi + carry
    state[1] = lo
    pcg_step(state)


@njit(cache=True, _nrt=False)
def next_uint64(state):
    """PCG64's next output (XSL-RR of the stepped state)."""
    pcg_step(state)
    value = state[0] ^ state[1]
    rot = state[0] >> _FIFTY_EIGHT
    return (value >> rot) | (value << ((np.uint64(64) - rot) & _SIXTY_THREE))


@njit(cache=True, _nrt=False)
def next_double(state):
    """``Generator.random()``: the top 53 bits of the next output, in [0, 1)."""
    return np.float64(next_uint64(state) >> _ELEVEN) * (1.0 / 9007199254740992.0)


@njit(cache=True, _nrt=False)
def seed_int(entropy, spawn_key, n_spawn, words, pool, out2):
    """``seeding._as_int(SeedSequence(entropy, spawn_key))``: (word 0 << 31) ^ word 1."""
    seed_pool(entropy, spawn_key, n_spawn, words, pool)
    generate_words(pool, out2[:2])
    return (out2[0] << 31) ^ out2[1]


@njit(cache=True)
def sequence_seeds(root, key_a, key_b, replication, n, world_seeds, pcg_states):
    """For worlds 0 .. n - 1 of a sequence: each ``world_seed`` (``seeding.world_seed`` with the
    label keys ``key_a``, ``key_b``) and its world's PCG64 state (``PCG64(SeedSequence(ws))``,
    as ``world.generate_world`` starts it), into int64[n] and uint64[n, 4]."""
    words = np.zeros(16, dtype=np.int64)
    pool = np.zeros(POOL_SIZE, dtype=np.int64)
    out = np.zeros(8, dtype=np.int64)
    spawn = np.zeros(4, dtype=np.int64)
    spawn[0] = key_a
    spawn[1] = key_b
    spawn[2] = replication
    for i in range(n):
        spawn[3] = i
        ws = seed_int(root, spawn, np.int64(4), words, pool, out)
        world_seeds[i] = ws
        seed_pool(ws, spawn, np.int64(0), words, pool)
        generate_words(pool, out)
        pcg_seed(out, pcg_states[i])


@njit(cache=True)
def system_states(world_seeds, system_key, out):
    """Each world's system stream state, ``rng.seed_state(seeding.system_seed(ws, label))``
    (``system_key`` the label's key), into int64 ``out``."""
    words = np.zeros(16, dtype=np.int64)
    pool = np.zeros(POOL_SIZE, dtype=np.int64)
    word = np.zeros(1, dtype=np.int64)
    spawn = np.zeros(1, dtype=np.int64)
    spawn[0] = system_key
    for i in range(world_seeds.shape[0]):
        seed_pool(world_seeds[i], spawn, np.int64(1), words, pool)
        generate_words(pool, word)
        out[i] = 0x9E3779B9 if word[0] == 0 else word[0]
