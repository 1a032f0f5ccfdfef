"""Sums and means over a stream, equal bit for bit to numpy's over the whole array.

A run's metrics are computed while it runs (its table is never held in memory), yet they
must be the very floats that ``numpy.mean`` / ``numpy.sum`` give on the recorded columns
(quadcosim.models.metrics, the batch reference). numpy sums float64 arrays by *pairwise
summation*: a block of fewer than 8 values is summed in order; a block of at most 128 values
with 8 running partial sums; a longer block is split into halves (the first rounded down to a
multiple of 8) that are summed recursively and added. The tree depends only on the number of
values, which is known before the run starts: :class:`PairwiseSum` walks that tree as the
values arrive, in O(log n) memory, and computes each leaf with numpy itself.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

#: numpy's PW_BLOCKSIZE: the largest block summed without splitting.
PAIRWISE_BLOCK = 128
_COMBINE = -1


def _plan(n: int) -> Iterator[int]:
    """numpy's summation tree of n values in post-order: leaf sizes, and _COMBINE (walked with
    an explicit stack: O(log n) memory, no generator per level)."""
    stack = [n]
    while stack:
        size = stack.pop()
        if size == _COMBINE or size <= PAIRWISE_BLOCK:
            yield size
            continue
        half = size // 2
        half -= half % 8
        stack += (_COMBINE, size - half, half)  # popped: the first half, the second, combine


class PairwiseSum:
    """The sum of ``n`` float64 values fed in pieces, as ``numpy.sum`` of all n computes it.

    Parameters
    ----------
    n : int
        The number of values that will be fed (≥ 1).

    Examples
    --------
    >>> s = PairwiseSum(5)
    >>> s.add(np.array([1.0, 2.0])); s.add(np.array([3.0, 4.0, 5.0]))
    >>> s.total()
    15.0
    """

    def __init__(self, n: int):
        if n < 1:
            raise ValueError(f"PairwiseSum needs n >= 1 values, got {n}")
        self.n = n
        self.count = 0
        self._plan = _plan(n)
        self._stack: list[float] = []
        self._leaf = np.empty(PAIRWISE_BLOCK)
        self._size = next(self._plan)
        self._filled = 0

    def add(self, values: np.ndarray) -> None:
        """Feed the next values (a 1-D float64 array)."""
        values = np.asarray(values, dtype=np.float64)
        start = 0
        while start < values.size:
            if self.count >= self.n:
                raise ValueError(f"more than the announced {self.n} values")
            if self._filled == 0 and values.size - start >= 2 * self._size:
                start = self._whole_leaves(values, start)
                continue
            take = min(self._size - self._filled, values.size - start)
            self._leaf[self._filled:self._filled + take] = values[start:start + take]
            self._filled += take
            self.count += take
            start += take
            if self._filled == self._size:
                self._leaf_done()

    def _whole_leaves(self, values: np.ndarray, start: int) -> int:
        """The leaves of the current size that ``values[start:]`` holds whole, summed in one
        numpy call (each row of a C-contiguous 2-D array is reduced as that 1-D leaf is:
        the same bits, tested); returns the first value not used."""
        size = self._size
        leaves = (values.size - start) // size
        block = np.ascontiguousarray(values[start:start + leaves * size])
        rows = np.add.reduce(block.reshape(leaves, size), axis=1)
        used = 0
        for leaf_sum in rows.tolist():
            if self._size != size:  # the plan moved on to another leaf size
                break
            self._push_leaf(leaf_sum)
            used += 1
        self.count += used * size
        return start + used * size

    def _leaf_done(self) -> None:
        # numpy sums a block of at most 128 values as the leaf of the whole array's tree
        self._filled = 0
        self._push_leaf(float(np.sum(self._leaf[:self._size])))

    def _push_leaf(self, leaf_sum: float) -> None:
        self._stack.append(leaf_sum)
        for op in self._plan:
            if op != _COMBINE:
                self._size = op
                return
            right = self._stack.pop()
            self._stack.append(self._stack.pop() + right)
        self._size = 0

    def total(self) -> float:
        """The sum (after all n values were fed)."""
        if self.count != self.n:
            raise ValueError(f"{self.count} of the announced {self.n} values were fed")
        return self._stack[0]

    def mean(self) -> float:
        """``numpy.mean`` of the n values."""
        return self.total() / self.n


__all__ = ["PAIRWISE_BLOCK", "PairwiseSum"]
