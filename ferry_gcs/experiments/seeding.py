"""Tour generators in bulk: the PCG64 state numpy would seed from a SeedSequence's next child.

The lab gives every tour a fresh generator, the next ``spawn(1)`` child of its lane's flight
stream (``job.py``). Built the ordinary way, ``Generator(PCG64(stream.spawn(1)[0]))`` plus the
ctypes view the compiled kernel reads costs ≈ 75 µs of numpy's Python-level seeding per tour:
≈ 9 ms of every trial step at the lab's 125 lanes. Here the next children of many streams are
mixed at once, in numpy uint32 arithmetic over the lanes (SeedSequence's entropy pool and
``generate_state``, numpy/random/bit_generator.pyx, as numpy computes them), seeded into PCG64
state in Python ints (``pcg64_set_seed``: state 0, one step, add the seed, one step), and
written into one generator per lane that is reused from tour to tour (its ctypes view is built
once). The states equal numpy's to the bit (tests/experiments/test_seeding.py compares them
with ``PCG64(SeedSequence(...))`` for many entropies, spawn keys and pool sizes).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

__all__ = ["ChildSeeds", "reseed", "words"]

_MASK32 = 0xFFFFFFFF
_MASK128 = (1 << 128) - 1
# SeedSequence's hash constants (bit_generator.pyx, after Melissa O'Neill's seed_seq_fe).
_INIT_A = 0x43B0D7E5
_MULT_A = 0x931E8875
_INIT_B = 0x8B51F9DD
_MULT_B = 0x58F38DED
_MIX_MULT_L = 0xCA01F9DD
_MIX_MULT_R = 0x4973F715
_XSHIFT = np.uint32(16)
_PCG64_MULT = (2549297995355413924 << 64) | 4865540595714422341
"""PCG_DEFAULT_MULTIPLIER_128 (numpy/random/src/pcg64/pcg64.h)."""

U32 = npt.NDArray[np.uint32]


def words(n: int) -> tuple[int, ...]:
    """A non-negative int as SeedSequence reads it: little-endian 32-bit words, 0 → (0,)."""
    if n < 0:
        raise ValueError(f"SeedSequence words of a negative int {n}")
    if n == 0:
        return (0,)
    out = []
    while n > 0:
        out.append(n & _MASK32)
        n >>= 32
    return tuple(out)


def _coerce(x: object) -> tuple[int, ...]:
    """SeedSequence's _coerce_to_uint32_array for ints and (nested) sequences of ints."""
    if isinstance(x, int | np.integer):
        return words(int(x))
    if isinstance(x, np.ndarray) and x.dtype == np.uint32:
        return tuple(int(v) for v in x.ravel())
    if isinstance(x, Sequence | np.ndarray):
        return tuple(w for v in x for w in _coerce(v))
    raise TypeError(f"cannot read {type(x).__name__} as SeedSequence entropy")


class ChildSeeds:
    """The children of one SeedSequence, taken in spawn order (the first is child
    ``seq.n_children_spawned``); ``seq`` itself is never advanced, so each ChildSeeds of the
    same sequence counts on its own."""

    __slots__ = ("base", "pool_size", "spawned")

    def __init__(self, seq: np.random.SeedSequence) -> None:
        # A child's assembled entropy (SeedSequence.get_assembled_entropy): the run entropy,
        # padded with zeros to the pool size (a child has a spawn key), the parent's spawn key,
        # then the child's index.
        run = _coerce(seq.entropy)
        run = (*run, *(0,) * max(0, int(seq.pool_size) - len(run)))
        self.base: tuple[int, ...] = (*run, *_coerce(seq.spawn_key))
        self.pool_size = int(seq.pool_size)
        self.spawned = int(seq.n_children_spawned)

    def skip(self) -> None:
        """Pass over the next child (as ``seq.spawn(1)`` whose child goes unused)."""
        self.spawned += 1

    def take(self) -> tuple[int, ...]:
        """The next child's assembled entropy words (and count it taken)."""
        k = self.spawned
        self.spawned += 1
        return (*self.base, *words(k))


def reseed(children: Sequence[ChildSeeds], generators: Sequence[np.random.Generator]) -> None:
    """Put each PCG64 ``generators[i]`` in the state ``PCG64(next child of children[i])`` has."""
    if len(children) != len(generators):
        raise ValueError(f"{len(children)} seed streams for {len(generators)} generators")
    groups: dict[tuple[int, int], list[int]] = {}
    entropy = [c.take() for c in children]
    for i, (c, e) in enumerate(zip(children, entropy, strict=True)):
        groups.setdefault((len(e), c.pool_size), []).append(i)
    for (_, pool_size), lanes in groups.items():
        state = _generate_state(_pools(np.array([entropy[i] for i in lanes], np.uint32), pool_size))
        for i, row in zip(lanes, state.tolist(), strict=True):
            _set_pcg64(generators[i], row)


def _hashmix(value: U32, hash_const: list[int]) -> U32:
    value = value ^ np.uint32(hash_const[0])
    hash_const[0] = (hash_const[0] * _MULT_A) & _MASK32
    value = value * np.uint32(hash_const[0])
    return value ^ (value >> _XSHIFT)


def _mix(x: U32, y: U32) -> U32:
    result = np.uint32(_MIX_MULT_L) * x - np.uint32(_MIX_MULT_R) * y
    return result ^ (result >> _XSHIFT)


def _pools(entropy: U32, pool_size: int) -> list[U32]:
    """SeedSequence.mix_entropy for each row of ``entropy`` (L, W): the pool, word by word."""
    n_lanes, n_words = entropy.shape
    hash_const = [_INIT_A]
    zero = np.zeros(n_lanes, np.uint32)
    mixer = [_hashmix(entropy[:, i] if i < n_words else zero, hash_const) for i in range(pool_size)]
    for i_src in range(pool_size):
        for i_dst in range(pool_size):
            if i_src != i_dst:
                mixer[i_dst] = _mix(mixer[i_dst], _hashmix(mixer[i_src], hash_const))
    for i_src in range(pool_size, n_words):
        for i_dst in range(pool_size):
            mixer[i_dst] = _mix(mixer[i_dst], _hashmix(entropy[:, i_src], hash_const))
    return mixer


def _generate_state(pool: list[U32]) -> npt.NDArray[np.uint64]:
    """SeedSequence.generate_state(4, np.uint64) per lane: (L, 4)."""
    hash_const = _INIT_B
    out = []
    for i_dst in range(8):
        value = pool[i_dst % len(pool)] ^ np.uint32(hash_const)
        hash_const = (hash_const * _MULT_B) & _MASK32
        value = value * np.uint32(hash_const)
        out.append(value ^ (value >> _XSHIFT))
    w = np.stack(out, axis=1).astype(np.uint64)  # (L, 8): little-endian pairs → uint64
    state: npt.NDArray[np.uint64] = w[:, 0::2] | (w[:, 1::2] << np.uint64(32))
    return state


def _set_pcg64(generator: np.random.Generator, seed_words: Sequence[int]) -> None:
    """pcg64_set_seed(seed = words 0-1, inc = words 2-3) into ``generator``'s PCG64."""
    bit_generator = generator.bit_generator
    if not isinstance(bit_generator, np.random.PCG64):
        raise TypeError(f"reseed needs PCG64 generators, got {type(bit_generator).__name__}")
    seed = (seed_words[0] << 64) | seed_words[1]
    inc = (((seed_words[2] << 64) | seed_words[3]) << 1 | 1) & _MASK128
    state = (inc + seed) & _MASK128  # 0·M + inc, then + seed
    state = (state * _PCG64_MULT + inc) & _MASK128
    bit_generator.state = {
        "bit_generator": "PCG64",
        "state": {"state": state, "inc": inc},
        "has_uint32": 0,
        "uinteger": 0,
    }
