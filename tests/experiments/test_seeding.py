"""Bulk tour seeding against numpy's own SeedSequence → PCG64, to the bit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ferry_gcs.experiments.seeding import ChildSeeds, reseed, words


def _numpy_states(seq: np.random.SeedSequence, n: int) -> list[dict]:
    return [np.random.PCG64(child).state for child in seq.spawn(n)]


def _fresh(n: int) -> list[np.random.Generator]:
    return [np.random.Generator(np.random.PCG64(0)) for _ in range(n)]


@pytest.mark.parametrize(
    ("entropy", "spawn_key", "pool_size"),
    [
        (2026, (0, 2, 3), 4),  # a lab flight stream: SeedSequence(seed).spawn(E)[e].spawn(3)[2]…
        (7, (), 4),
        (2**40 + 5, (1,), 4),  # two entropy words
        (0, (5, 2**33), 8),  # a two-word key element, a larger pool
        ([1, 2, 3, 4, 5, 6], (3,), 4),  # more run entropy than the pool holds
        (2**130 + 17, (), 5),
    ],
)
def test_each_child_is_numpys_child(entropy, spawn_key, pool_size) -> None:
    seq = np.random.SeedSequence(entropy, spawn_key=spawn_key, pool_size=pool_size)
    twin = np.random.SeedSequence(entropy, spawn_key=spawn_key, pool_size=pool_size)
    seeds = ChildSeeds(seq)
    gens = _fresh(3)
    # Children 0, 1, 2 into three generators at once, child 3 skipped, child 4 alone.
    reseed([seeds] * 3, gens)
    seeds.skip()
    reseed([seeds], gens[:1])
    want = _numpy_states(twin, 5)
    assert [g.bit_generator.state for g in gens] == [want[4], want[1], want[2]]
    assert seq.n_children_spawned == 0  # the sequence itself is never advanced


def test_the_generator_then_draws_numpys_numbers() -> None:
    seq = np.random.SeedSequence(11).spawn(4)[3]
    gen = _fresh(1)[0]
    gen.random(7)  # whatever it drew before, and a cached half of a 64-bit word
    gen.integers(0, 10, dtype=np.uint32)
    reseed([ChildSeeds(seq)], [gen])
    ref = np.random.Generator(np.random.PCG64(seq.spawn(1)[0]))
    np.testing.assert_array_equal(gen.random(5), ref.random(5))
    np.testing.assert_array_equal(gen.integers(0, 2**32, 5, dtype=np.uint32),
                                  ref.integers(0, 2**32, 5, dtype=np.uint32))  # fmt: skip


def test_streams_of_different_shapes_in_one_call() -> None:
    seqs = [
        np.random.SeedSequence(1, spawn_key=(2,)),
        np.random.SeedSequence(2**64, spawn_key=(1, 2, 3)),
        np.random.SeedSequence(5, pool_size=6),
    ]
    gens = _fresh(3)
    reseed([ChildSeeds(s) for s in seqs], gens)
    assert [g.bit_generator.state for g in gens] == [_numpy_states(s, 1)[0] for s in seqs]


@settings(max_examples=40, deadline=None)
@given(
    entropy=st.integers(0, 2**96),
    spawn_key=st.lists(st.integers(0, 2**40), max_size=4),
    first_child=st.integers(0, 2**33),
)
def test_any_entropy_key_and_child_index(entropy, spawn_key, first_child) -> None:
    seq = np.random.SeedSequence(entropy, spawn_key=tuple(spawn_key))
    seeds = ChildSeeds(seq)
    seeds.spawned = first_child
    gens = _fresh(1)
    reseed([seeds], gens)
    child = np.random.SeedSequence(entropy, spawn_key=(*spawn_key, first_child))
    assert gens[0].bit_generator.state == np.random.PCG64(child).state


def test_words_and_refusals() -> None:
    assert words(0) == (0,) and words(5) == (5,) and words(2**32 + 3) == (3, 1)
    with pytest.raises(ValueError, match="negative"):
        words(-1)
    with pytest.raises(ValueError, match="2 seed streams for 1 generators"):
        reseed([ChildSeeds(np.random.SeedSequence(1))] * 2, _fresh(1))
    with pytest.raises(TypeError, match="PCG64"):
        reseed([ChildSeeds(np.random.SeedSequence(1))], [np.random.Generator(np.random.MT19937(1))])
