"""paper.online.PairwiseSum: numpy's pairwise sum of a whole array, fed in pieces."""

from __future__ import annotations

import numpy as np
import pytest

from quadcosim.paper.online import PAIRWISE_BLOCK, PairwiseSum


def bits(x) -> np.ndarray:
    return np.asarray(x, dtype=np.float64).view(np.uint64)


def values(rng, n: int) -> np.ndarray:
    """Values of every sign and of magnitudes 1e-8 … 1e8: their sum depends on the order."""
    return rng.standard_normal(n) * 10.0 ** rng.uniform(-8, 8, n)


@pytest.mark.parametrize("n", [1, 7, 8, 9, 127, 128, 129, 255, 256, 1000, 4097, 30001, 40000,
                               100_003])
def test_the_sum_of_any_pieces_is_numpys_sum(n):
    rng = np.random.default_rng(n)
    data = values(rng, n)
    for pieces in ("one", "ones", "random", "blocks", "strided"):
        total = PairwiseSum(n)
        if pieces == "one":
            total.add(data)
        elif pieces == "ones":
            for i in range(min(n, 3000)):
                total.add(data[i:i + 1])
            total.add(data[min(n, 3000):])
        elif pieces == "random":
            cuts = np.sort(rng.integers(0, n + 1, size=min(n, 60)))
            for a, b in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [n]])):
                total.add(data[a:b])
        elif pieces == "blocks":  # the execution's blocks of recorded rows
            for a in range(0, n, 512):
                total.add(data[a:a + 512])
        else:  # a column of a block: a view with a stride, as the tracking metrics feed it
            table = np.stack([data, -data], axis=1)
            for a in range(0, n, 300):
                total.add(table[a:a + 300, 0])
        assert bits(total.total()) == bits(np.sum(data)), pieces
        assert bits(total.mean()) == bits(np.mean(data)), pieces


def test_rows_of_a_2d_array_are_reduced_as_1d_leaves():
    """The property PairwiseSum's batched leaves rely on, for every leaf size."""
    rng = np.random.default_rng(0)
    for size in range(1, PAIRWISE_BLOCK + 1):
        for leaves in (2, 3, 17, 400):
            data = values(rng, size * leaves)
            one_by_one = [np.sum(data[i * size:(i + 1) * size]) for i in range(leaves)]
            rows = np.add.reduce(data.reshape(leaves, size), axis=1)
            assert np.array_equal(bits(rows), bits(one_by_one)), (size, leaves)


def test_feeding_too_many_or_too_few_values_is_an_error():
    total = PairwiseSum(300)
    total.add(np.ones(200))
    with pytest.raises(ValueError, match="200 of the announced 300"):
        total.total()
    with pytest.raises(ValueError, match="more than the announced 300"):
        total.add(np.ones(101))
    with pytest.raises(ValueError, match="n >= 1"):
        PairwiseSum(0)
