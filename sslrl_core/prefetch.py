"""Sample the next batch while the current update runs: one background thread, pinned buffers, a CUDA stream.

``next()`` hands out the batch prepared during the previous call (sampling one on the spot the first time),
then draws the indices of the following batch on the calling thread and gathers them in the background: on
CUDA on a side stream (the gather's copies and kernels then overlap the update on the default stream), on a
CPU in a plain thread.

What changes, and what does not:

- The index draws are the same sequence of ``rng`` calls as sampling each step, made on the calling thread,
  so a run is deterministic for a seed. But batch t + 1 is drawn right after batch t, before transition t is
  added: one step of lookahead (DrQ-v2's loader workers run thousands of transitions behind). A run with the
  prefetcher is therefore not the same run as one without it; it is its own reproducible run.
- ``cancel()`` drops the prepared batch and rewinds ``rng`` to before its draw. The agent calls it whenever
  its state is saved, so a checkpoint never holds a half-drawn batch, and a resumed run equals the
  uninterrupted one (both cancel at the same step).
- A gather in flight must not read frames the replay is overwriting: the sampler installs itself as the
  replay's ``before_write`` hook, so every write first waits for the gather (and, on CUDA, orders the
  default stream after the gather's stream).
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np
import torch

from sslrl_core.replay import Batch, FrameReplayBuffer


class PrefetchSampler:
    def __init__(self, replay: FrameReplayBuffer, batch_size: int, rng: np.random.Generator,
                 device: str | torch.device = "cpu") -> None:
        if replay.before_write is not None:
            raise RuntimeError("this replay buffer already has a prefetcher; close it first")
        self.replay = replay
        self.rng = rng
        self.batch_size = batch_size
        self.device = torch.device(device)
        cuda = self.device.type == "cuda" and torch.cuda.is_available()
        self._stream = torch.cuda.Stream(self.device) if cuda else None
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="replay-prefetch")
        self._pending: Future | None = None
        self._rng_before: dict | None = None
        self._rng_after: dict | None = None
        replay.before_write = self.wait

    # --- the sampler ---------------------------------------------------------------------------------
    def next(self) -> Batch:
        batch = self._collect() if self._pending is not None else self.replay.sample(self.batch_size, self.rng)
        self._launch()
        return batch

    def _launch(self) -> None:
        self._rng_before = self.rng.bit_generator.state
        indices = self.replay.sample_indices(self.batch_size, self.rng)
        self._rng_after = self.rng.bit_generator.state
        if self._stream is not None:  # frames written on the default stream must land before the side stream reads
            self._stream.wait_stream(torch.cuda.current_stream(self.device))
        self._pending = self._executor.submit(self._gather, indices)

    def _gather(self, indices: np.ndarray) -> tuple[Batch, torch.cuda.Event | None]:
        if self._stream is None:
            return self.replay.gather(indices), None
        with torch.cuda.stream(self._stream):
            batch = self.replay.gather(indices)
            event = torch.cuda.Event()
            event.record(self._stream)
        return batch, event

    def _collect(self) -> Batch:
        batch, event = self._pending.result()
        self._pending = None
        if event is not None:
            stream = torch.cuda.current_stream(self.device)
            stream.wait_event(event)
            for tensor in batch:  # allocated on the side stream, used on this one
                if isinstance(tensor, torch.Tensor) and tensor.is_cuda:
                    tensor.record_stream(stream)
        return batch

    # --- synchronisation -----------------------------------------------------------------------------
    def wait(self) -> None:
        """Block until the pending gather has read the replay (the replay's ``before_write`` hook)."""
        if self._pending is None:
            return
        _, event = self._pending.result()
        if event is not None:
            torch.cuda.current_stream(self.device).wait_event(event)

    def cancel(self) -> None:
        """Drop the prepared batch and rewind ``rng`` to before its draw."""
        if self._pending is None:
            return
        self.wait()
        if self.rng.bit_generator.state != self._rng_after:
            raise RuntimeError("the sampling rng was used while a prefetched batch was pending; "
                               "the prefetcher cannot rewind it")
        self.rng.bit_generator.state = self._rng_before
        self._pending = None

    def close(self) -> None:
        self.cancel()
        self._executor.shutdown(wait=True)
        if self.replay.before_write == self.wait:
            self.replay.before_write = None
