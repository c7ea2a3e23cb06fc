"""Replay for an accelerator: the frames kept on the device where they fit, else gathered into pinned memory.

Both classes are a ``FrameReplayBuffer`` whose ``gather`` returns a ``Batch`` of tensors on ``device``. The
index arithmetic (which frames make each stack, episode-start clamping, the valid range) stays on the host in
the base class, so sampling, checkpoints and the batch contents are exactly those of ``FrameReplayBuffer``:

- ``DeviceFrameReplay``: the frame ring (a ``DeviceFrameStore``) is one uint8 tensor on the device (30 KB per
  3x100x100 frame, 3 GB
  per 100k transitions). A batch costs one host-to-device copy of its (B, k + 1) frame slots and its
  (action, reward, not_done) scalars, and one gather on the device that rebuilds s_t's and s_{t+1}'s stacks.
- ``PinnedFrameReplay``: the frames stay in host memory; ``gather`` writes them straight into one of two
  pinned staging buffers and copies them to the device without blocking. An event per staging buffer keeps a
  gather from overwriting a buffer whose copy is still in flight.

``make_frame_replay`` picks one: the plain host buffer on a CPU device, the device ring where it fits in
``memory_fraction`` of the free device memory, pinned gathers otherwise. Without CUDA, pinning and events
are skipped and the copies are plain, which is what the CPU tests run.
"""

from __future__ import annotations

import numpy as np
import torch

from sslrl_core.frame_store import FrameStore
from sslrl_core.replay import Batch, FrameReplayBuffer

DEFAULT_MEMORY_FRACTION = 0.5
"""Share of the free device memory the frame ring may take (the rest is for the networks and activations)."""


def _cuda(device: torch.device) -> bool:
    return device.type == "cuda" and torch.cuda.is_available()


class StagingBuffers:
    """Two reusable host buffers per array (pinned on CUDA) and their non-blocking copies to ``device``.

    ``host(shapes)`` hands out the next buffer set, first waiting until that set's previous copy has left
    the host; ``upload`` starts the copies and records the event the next ``host`` call waits on.
    """

    def __init__(self, device: torch.device, count: int = 2) -> None:
        self.device = torch.device(device)
        self.pin = _cuda(self.device)
        self._sets: list[dict[str, torch.Tensor]] = [{} for _ in range(count)]
        self._events: list[torch.cuda.Event | None] = [None] * count
        self._next = 0
        self.bytes_uploaded = 0
        """Bytes handed to ``upload`` so far (host-to-device on an accelerator; the benchmark reads it)."""

    def host(self, shapes: dict[str, tuple[tuple[int, ...], torch.dtype]]) -> dict[str, np.ndarray]:
        i = self._next
        if self._events[i] is not None:
            self._events[i].synchronize()
        current = self._sets[i]
        for name, (shape, dtype) in shapes.items():
            if name not in current or tuple(current[name].shape) != tuple(shape) or current[name].dtype != dtype:
                current[name] = torch.empty(shape, dtype=dtype, pin_memory=self.pin)
        return {name: current[name].numpy() for name in shapes}

    def upload(self, names: tuple[str, ...]) -> dict[str, torch.Tensor]:
        i = self._next
        current = self._sets[i]
        out = {}
        for name in names:
            out[name] = current[name].to(self.device, non_blocking=self.pin)
            self.bytes_uploaded += current[name].nbytes
        if self.pin:
            event = torch.cuda.Event()
            event.record()
            self._events[i] = event
        elif self.device.type == "cpu":
            # The "upload" aliases the staging buffer: hand out copies so the next gather cannot change them.
            out = {name: t.clone() for name, t in out.items()}
        self._next = (i + 1) % len(self._sets)
        return out


def _scalars(buf: FrameReplayBuffer, slots: np.ndarray, out: np.ndarray) -> None:
    """action | reward | not_done of ``slots`` side by side in one float32 array (one copy instead of three)."""
    a = buf.action_shape[0] if buf.action_shape else 1
    np.take(buf._action.reshape(buf.capacity, -1), slots, axis=0, out=out[:, :a], mode="clip")
    np.take(buf._reward, slots, out=out[:, a], mode="clip")
    np.take(buf._not_done, slots, out=out[:, a + 1], mode="clip")


def _split_scalars(buf: FrameReplayBuffer, packed: torch.Tensor) -> tuple[torch.Tensor, ...]:
    a = buf.action_shape[0] if buf.action_shape else 1
    # Contiguous, as the host buffer's arrays are: a strided column would sum in another order (batch_reward).
    action = packed[:, :a].reshape(packed.shape[0], *buf.action_shape).contiguous()
    return action, packed[:, a:a + 1].contiguous(), packed[:, a + 1:a + 2].contiguous()


def _scalar_width(buf: FrameReplayBuffer) -> int:
    return int(np.prod(buf.action_shape)) + 2


class DeviceFrameStore(FrameStore):
    """The frame ring as one uint8 tensor on ``device`` (index arithmetic and counters stay on the host)."""

    def __init__(self, obs_shape: tuple[int, int, int], frame_stack: int, capacity: int,
                 device: str | torch.device) -> None:
        self.device = torch.device(device)
        super().__init__(obs_shape, frame_stack, capacity)

    def allocate(self) -> torch.Tensor:
        return torch.zeros((self.capacity, *self.frame_shape), dtype=torch.uint8, device=self.device)

    def put(self, slots, frames: np.ndarray) -> None:
        if np.isscalar(slots) or np.ndim(slots) == 0:
            self.ring[int(slots)].copy_(torch.from_numpy(np.ascontiguousarray(frames)), non_blocking=True)
            return
        slots = torch.as_tensor(np.asarray(slots), device=self.device)
        self.ring.index_copy_(0, slots, torch.as_tensor(np.ascontiguousarray(frames)).to(self.device))

    def read(self, slots: np.ndarray) -> np.ndarray:
        return self.ring.index_select(0, torch.as_tensor(slots, device=self.device)).cpu().numpy()

    def gather(self, slots: np.ndarray) -> torch.Tensor:
        flat = torch.as_tensor(np.asarray(slots).reshape(-1), device=self.device)
        return self.ring.index_select(0, flat).view(*np.shape(slots), *self.frame_shape)

    def nbytes(self) -> int:
        return self.ring.numel() * self.ring.element_size()


class DeviceFrameReplay(FrameReplayBuffer):
    """The frame ring on ``device``; stacks are rebuilt there by index (see the module docstring)."""

    def __init__(self, capacity: int, obs_shape: tuple[int, int, int], frame_stack: int,
                 action_shape: tuple[int, ...], frame_capacity: int | None = None,
                 device: str | torch.device = "cpu") -> None:
        self.device = torch.device(device)
        super().__init__(capacity, obs_shape, frame_stack, action_shape, frame_capacity)
        self.staging = StagingBuffers(self.device)

    def _make_frame_store(self, obs_shape: tuple[int, int, int], frame_stack: int,
                          frame_capacity: int) -> DeviceFrameStore:
        return DeviceFrameStore(obs_shape, frame_stack, frame_capacity, self.device)

    def gather(self, indices: np.ndarray) -> Batch:
        slots, frame_slots = self.stack_slots(indices)
        b, k1 = frame_slots.shape
        host = self.staging.host({"frame_slots": ((b, k1), torch.int64),
                                  "scalars": ((b, _scalar_width(self)), torch.float32)})
        host["frame_slots"][...] = frame_slots
        _scalars(self, slots, host["scalars"])
        dev = self.staging.upload(("frame_slots", "scalars"))
        frames = self.frames.ring.index_select(0, dev["frame_slots"].view(-1)).view(b, k1, *self.frame_shape)
        k = self.frame_stack
        c, h, w = self.frame_shape
        obs = frames[:, :k].reshape(b, k * c, h, w)
        next_obs = frames[:, 1:].reshape(b, k * c, h, w)
        action, reward, not_done = _split_scalars(self, dev["scalars"])
        return Batch(obs, action, reward, next_obs, not_done)


class PinnedFrameReplay(FrameReplayBuffer):
    """Frames in host memory, gathered into pinned staging buffers and copied to ``device`` without blocking."""

    def __init__(self, capacity: int, obs_shape: tuple[int, int, int], frame_stack: int,
                 action_shape: tuple[int, ...], frame_capacity: int | None = None,
                 device: str | torch.device = "cpu") -> None:
        super().__init__(capacity, obs_shape, frame_stack, action_shape, frame_capacity)
        self.device = torch.device(device)
        self.staging = StagingBuffers(self.device)

    def gather(self, indices: np.ndarray) -> Batch:
        slots, frame_slots = self.stack_slots(indices)
        b, k1 = frame_slots.shape
        c, h, w = self.frame_shape
        k = self.frame_stack
        host = self.staging.host({"obs": ((b, k * c, h, w), torch.uint8), "next_obs": ((b, k * c, h, w), torch.uint8),
                                  "scalars": ((b, _scalar_width(self)), torch.float32)})
        # Gather each stack straight into its staging buffer: no intermediate (B, k + 1) frame array
        # ("clip" only so that numpy writes into `out` unbuffered: the slots are valid already).
        ring = self.frames.ring
        np.take(ring, frame_slots[:, :k], axis=0, out=host["obs"].reshape(b, k, c, h, w), mode="clip")
        np.take(ring, frame_slots[:, 1:], axis=0, out=host["next_obs"].reshape(b, k, c, h, w), mode="clip")
        _scalars(self, slots, host["scalars"])
        dev = self.staging.upload(("obs", "next_obs", "scalars"))
        action, reward, not_done = _split_scalars(self, dev["scalars"])
        return Batch(dev["obs"], action, reward, dev["next_obs"], not_done)


def frame_ring_bytes(capacity: int, obs_shape: tuple[int, int, int], frame_stack: int) -> int:
    channels, height, width = obs_shape
    frames = FrameReplayBuffer.default_frame_capacity(capacity, frame_stack)
    return frames * (channels // frame_stack) * height * width


def make_frame_replay(capacity: int, obs_shape: tuple[int, int, int], frame_stack: int,
                      action_shape: tuple[int, ...], device: str | torch.device,
                      memory_fraction: float = DEFAULT_MEMORY_FRACTION) -> FrameReplayBuffer:
    """The replay that suits ``device`` (see the module docstring)."""
    device = torch.device(device)
    if device.type == "cpu":
        return FrameReplayBuffer(capacity, obs_shape, frame_stack, action_shape)
    if device_ring_fits(capacity, obs_shape, frame_stack, device, memory_fraction):
        return DeviceFrameReplay(capacity, obs_shape, frame_stack, action_shape, device=device)
    return PinnedFrameReplay(capacity, obs_shape, frame_stack, action_shape, device=device)


def device_ring_fits(capacity: int, obs_shape: tuple[int, int, int], frame_stack: int, device: torch.device,
                     memory_fraction: float = DEFAULT_MEMORY_FRACTION) -> bool:
    if not _cuda(device):
        return False
    free, _total = torch.cuda.mem_get_info(device)
    return frame_ring_bytes(capacity, obs_shape, frame_stack) <= memory_fraction * free


def to_device_replay(buf: FrameReplayBuffer, device: str | torch.device,
                     memory_fraction: float = DEFAULT_MEMORY_FRACTION) -> FrameReplayBuffer:
    """The same contents (e.g. a loaded checkpoint's replay) in the replay that suits ``device``."""
    out = make_frame_replay(buf.capacity, buf.obs_shape, buf.frame_stack, buf.action_shape, device, memory_fraction)
    if type(out) is type(buf):
        return buf
    if out.frame_capacity != buf.frame_capacity:  # a buffer built with an explicit frame_capacity
        cls = type(out)
        out = cls(buf.capacity, buf.obs_shape, buf.frame_stack, buf.action_shape, buf.frame_capacity, device=device)
    copy_contents(buf, out)
    return out


def copy_contents(src: FrameReplayBuffer, dst: FrameReplayBuffer) -> None:
    """Counters, transition rings and frames of ``src`` into the empty ``dst`` of the same geometry."""
    for name in ("_obs_frame", "_ep_start", "_action", "_reward", "_not_done"):
        getattr(dst, name)[...] = getattr(src, name)
    for name in ("_transitions_written", "_first_valid"):
        setattr(dst, name, getattr(src, name))
    dst.frames.copy_from(src.frames)
