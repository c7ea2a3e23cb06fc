"""Training metrics that stay on the device until they are logged.

Reading a CUDA tensor's value (``float(t)``, ``t.item()``) makes the host wait for every kernel queued
before it. An update therefore returns its metrics as 0-dim tensors; they are read once, all together, when a
record is written (``to_floats`` makes one transfer for the whole dict), so the host can queue the next
update or step the environment while the device computes.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping

import numpy as np
import torch

Metric = torch.Tensor | float


def to_floats(metrics: Mapping[str, Metric]) -> dict[str, float]:
    """Plain floats; tensors are read with one device-to-host copy."""
    keys = [k for k, v in metrics.items() if isinstance(v, torch.Tensor)]
    out = {k: float(v) for k, v in metrics.items() if not isinstance(v, torch.Tensor)}
    if keys:
        values = torch.stack([metrics[k].detach().reshape(()).double() for k in keys]).tolist()
        out.update(zip(keys, values, strict=True))
    return {k: out[k] for k in metrics}


class MetricMeans:
    """Collects per-update metrics (tensors or floats) and gives their means when a record is logged."""

    def __init__(self) -> None:
        self._values: dict[str, list[Metric]] = defaultdict(list)

    def add(self, metrics: Mapping[str, Metric]) -> None:
        for key, value in metrics.items():
            self._values[key].append(value.detach() if isinstance(value, torch.Tensor) else value)

    def __len__(self) -> int:
        return len(self._values)

    def means(self) -> dict[str, float]:
        """Means since the last call, then empty. One device-to-host copy for all of them; the mean itself is
        ``np.mean`` of the floats, as it was computed before metrics stayed on the device."""
        flat = [v for values in self._values.values() for v in values]
        tensors = [v.reshape(()).double() for v in flat if isinstance(v, torch.Tensor)]
        read = iter(torch.stack([t.to(tensors[0].device) for t in tensors]).tolist() if tensors else [])
        floats = [next(read) if isinstance(v, torch.Tensor) else float(v) for v in flat]
        means, i = {}, 0
        for key, values in self._values.items():
            means[key] = float(np.mean(floats[i:i + len(values)]))
            i += len(values)
        self._values.clear()
        return means
