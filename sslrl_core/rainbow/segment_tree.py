"""A vectorised sum tree: O(log N) priority updates and proportional sampling by prefix sum."""

from __future__ import annotations

import numpy as np


class SumTree:
    """Leaves 0..capacity-1 hold non-negative priorities; internal node i holds the sum of nodes 2i and 2i+1."""

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError("sum tree capacity must be >= 1")
        self.capacity = capacity
        size = 1
        while size < capacity:
            size *= 2
        self.size = size
        self.nodes = np.zeros(2 * size, dtype=np.float64)

    def total(self) -> float:
        return float(self.nodes[1])

    def values(self, leaves: np.ndarray) -> np.ndarray:
        return self.nodes[np.asarray(leaves) + self.size]

    def update(self, leaves: np.ndarray, values: np.ndarray) -> None:
        leaves = np.asarray(leaves, dtype=np.int64).ravel()
        if leaves.size == 0:
            return
        values = np.broadcast_to(np.asarray(values, dtype=np.float64), leaves.shape)
        if np.any(values < 0) or not np.all(np.isfinite(values)):
            raise ValueError("priorities must be finite and >= 0")
        if leaves.min() < 0 or leaves.max() >= self.capacity:
            raise IndexError(f"leaf index out of range [0, {self.capacity})")
        self.nodes[leaves + self.size] = values
        # All leaves sit at the same depth, so one level at a time recomputes every touched parent.
        parents = np.unique((leaves + self.size) // 2)
        while True:
            self.nodes[parents] = self.nodes[2 * parents] + self.nodes[2 * parents + 1]
            if parents[0] == 1:
                break
            parents = np.unique(parents // 2)

    def find(self, prefix: np.ndarray) -> np.ndarray:
        """Leaf whose cumulative-sum interval contains each value of ``prefix`` (values in [0, total))."""
        if self.total() <= 0:
            raise RuntimeError("cannot sample from a sum tree whose priorities are all zero")
        value = np.minimum(np.asarray(prefix, dtype=np.float64), np.nextafter(self.total(), 0.0))
        node = np.ones(value.shape, dtype=np.int64)
        while node[0] < self.size:
            left = 2 * node
            left_sum, right_sum = self.nodes[left], self.nodes[left + 1]
            # Going right needs mass there; rounding can never push a sample onto a zero-priority leaf.
            go_right = (value >= left_sum) & (right_sum > 0)
            value = np.where(go_right, np.minimum(value - left_sum, np.nextafter(right_sum, 0.0)),
                             np.minimum(value, np.nextafter(left_sum, 0.0)))
            node = np.where(go_right, left + 1, left)
        return node - self.size
