"""Batched image augmentations on uint8 (B, C, H, W) tensors, on whatever device the batch is on.

Offsets are drawn per sample (or, with ``per_batch``, one offset for the whole batch, as torchvision's
``RandomCrop`` does on a batch tensor and the authors' ELo-SAC code crops) from a CPU ``torch.Generator`` (so
runs are reproducible and resumable on any device) and then applied: on CPU by numpy slicing (a memcpy,
10-50x faster than torch advanced indexing there), on an accelerator by one gather kernel. Every view converts
to float only after cropping.
"""

from __future__ import annotations

import abc

import numpy as np
import torch
from torch import nn

from sslrl_core.config import AugmentConfig


def _check_batch(x: torch.Tensor) -> None:
    if x.dim() != 4:
        raise ValueError(f"augmentations take (B, C, H, W) batches, got shape {tuple(x.shape)}")


def crop_at(x: torch.Tensor, top: torch.Tensor, left: torch.Tensor, size: int) -> torch.Tensor:
    """Crop ``size`` x ``size`` windows of each sample at per-sample ``top``/``left`` (long tensors, length B)."""
    _check_batch(x)
    batch = x.shape[0]
    if x.device.type == "cpu":
        arr = x.numpy()
        tops, lefts = top.tolist(), left.tolist()
        out = np.empty((batch, x.shape[1], size, size), dtype=arr.dtype)
        for i in range(batch):
            out[i] = arr[i, :, tops[i]:tops[i] + size, lefts[i]:lefts[i] + size]
        return torch.from_numpy(out)
    ar = torch.arange(size, device=x.device)
    # non_blocking: the offsets are fresh host tensors, so the copy need not wait for the queued update.
    rows = (top.to(x.device, non_blocking=True)[:, None] + ar)[:, :, None]
    cols = (left.to(x.device, non_blocking=True)[:, None] + ar)[:, None, :]
    bidx = torch.arange(batch, device=x.device)[:, None, None]
    return x.permute(0, 2, 3, 1)[bidx, rows, cols].permute(0, 3, 1, 2).contiguous()


def center_offset(full: int, size: int) -> int:
    return (full - size) // 2


def elo_buffer_offset(full: int, stored: int, size: int) -> int:
    """The top of the authors' ELo-SAC crop window of side ``size`` in a ``full`` frame: their buffer centre-crops
    to ``stored`` (``center_crop_image``: offset floored), then torchvision's ``CenterCrop(size)`` takes
    ``int(round((stored - size) / 2))`` (Python's round: half to even)."""
    return center_offset(full, stored) + int(round((stored - size) / 2.0))


def elo_buffer_size(*views: AugmentConfig) -> int | None:
    """S of the authors' buffer: the largest magnitude of the views cropped with ``centre: elo-buffer``."""
    sizes = [v.magnitude for v in views if v.centre == "elo-buffer" and v.kind == "crop" and v.magnitude is not None]
    return max(sizes) if sizes else None


class ImageAugmentation(nn.Module, abc.ABC):
    """Base: ``forward`` draws a random view, ``eval_view`` the deterministic one used for acting."""

    def __init__(self, generator: torch.Generator | None = None) -> None:
        super().__init__()
        self.generator = generator if generator is not None else torch.Generator().manual_seed(0)
        self.per_batch = False
        """One offset shared by every sample of a batch (set by build_augmentation from AugmentConfig.per_batch)."""

    @abc.abstractmethod
    def output_size(self, in_size: int) -> int:
        """See the class docstring."""

    @abc.abstractmethod
    def sample_offsets(self, batch: int, in_size: int) -> tuple[torch.Tensor, torch.Tensor]:
        """See the class docstring."""

    @abc.abstractmethod
    def apply(self, x: torch.Tensor, top: torch.Tensor, left: torch.Tensor) -> torch.Tensor:
        """See the class docstring."""

    @abc.abstractmethod
    def eval_view(self, x: torch.Tensor) -> torch.Tensor:
        """See the class docstring."""

    def forward(self, x: torch.Tensor, return_offsets: bool = False):
        _check_batch(x)
        if x.shape[-1] != x.shape[-2]:
            raise ValueError(f"square frames expected, got {tuple(x.shape[-2:])}")
        top, left = self.sample_offsets(x.shape[0], x.shape[-1])
        out = self.apply(x, top, left)
        return (out, (top, left)) if return_offsets else out

    def _randint(self, low: int, high_inclusive: int, batch: int) -> torch.Tensor:
        if self.per_batch:
            return torch.randint(low, high_inclusive + 1, (1,), generator=self.generator).expand(batch).clone()
        return torch.randint(low, high_inclusive + 1, (batch,), generator=self.generator)


class CenterCrop(ImageAugmentation):
    """No augmentation: the centre ``out_size`` patch (SAC-NoAug, and acting for every crop view)."""

    def __init__(self, out_size: int, generator: torch.Generator | None = None) -> None:
        super().__init__(generator)
        self.out_size = out_size

    def output_size(self, in_size: int) -> int:
        _need(in_size >= self.out_size, f"frame size {in_size} is smaller than the crop {self.out_size}")
        return self.out_size

    def sample_offsets(self, batch: int, in_size: int) -> tuple[torch.Tensor, torch.Tensor]:
        self.output_size(in_size)
        off = torch.full((batch,), center_offset(in_size, self.out_size), dtype=torch.long)
        return off, off.clone()

    def apply(self, x: torch.Tensor, top: torch.Tensor, left: torch.Tensor) -> torch.Tensor:
        return crop_at(x, top, left, self.out_size)

    def eval_view(self, x: torch.Tensor) -> torch.Tensor:
        return self.forward(x)


class RandomCrop(ImageAugmentation):
    """Centre crop to ``magnitude`` then a per-sample random crop to ``out_size`` (the paper's m scheme).

    Done as one crop whose offsets are confined to the central ``magnitude`` window; every offset in
    [0, magnitude - out_size] is possible (CURL's numpy crop misses the last one).
    """

    def __init__(self, out_size: int, magnitude: int | None = None, generator: torch.Generator | None = None,
                 buffer_size: int | None = None) -> None:
        super().__init__(generator)
        self.out_size = out_size
        self.magnitude = magnitude
        self.buffer_size = buffer_size
        """S of the authors' ELo buffer (``AugmentConfig.centre: elo-buffer``): the window is placed as their code
        places it (``elo_buffer_offset``); None: the centre window, offset floored."""

    def _window(self, in_size: int) -> int:
        m = in_size if self.magnitude is None else self.magnitude
        _need(m <= in_size, f"augmentation magnitude {m} exceeds the stored frame size {in_size}; "
                            f"render frames at >= {m} pixels (train option image_size)")
        _need(m >= self.out_size, f"magnitude {m} is smaller than the crop {self.out_size}")
        return m

    def output_size(self, in_size: int) -> int:
        self._window(in_size)
        return self.out_size

    def sample_offsets(self, batch: int, in_size: int) -> tuple[torch.Tensor, torch.Tensor]:
        m = self._window(in_size)
        stored = None if self.buffer_size is None else min(self.buffer_size, in_size)
        base = center_offset(in_size, m) if stored is None or stored < m else elo_buffer_offset(in_size, stored, m)
        span = m - self.out_size
        return base + self._randint(0, span, batch), base + self._randint(0, span, batch)

    def apply(self, x: torch.Tensor, top: torch.Tensor, left: torch.Tensor) -> torch.Tensor:
        return crop_at(x, top, left, self.out_size)

    def eval_view(self, x: torch.Tensor) -> torch.Tensor:
        size = x.shape[-1]
        self._window(size)
        off = torch.full((x.shape[0],), center_offset(size, self.out_size), dtype=torch.long)
        return crop_at(x, off, off.clone(), self.out_size)


class RandomShift(ImageAugmentation):
    """DrQ: centre crop to ``out_size``, replicate-pad by ``pad``, random crop back to ``out_size``.

    Offsets are reported in padded coordinates: 0..2*pad, with ``pad`` meaning no shift.
    """

    def __init__(self, out_size: int, pad: int = 4, generator: torch.Generator | None = None) -> None:
        super().__init__(generator)
        self.out_size = out_size
        self.pad = pad

    def output_size(self, in_size: int) -> int:
        _need(in_size >= self.out_size, f"frame size {in_size} is smaller than {self.out_size}")
        return self.out_size

    def sample_offsets(self, batch: int, in_size: int) -> tuple[torch.Tensor, torch.Tensor]:
        self.output_size(in_size)
        return self._randint(0, 2 * self.pad, batch), self._randint(0, 2 * self.pad, batch)

    def padded(self, x: torch.Tensor) -> torch.Tensor:
        size = x.shape[-1]
        c = center_offset(size, self.out_size)
        core = x[:, :, c:c + self.out_size, c:c + self.out_size]
        if x.device.type == "cpu":
            p = self.pad
            return torch.from_numpy(np.pad(core.numpy(), ((0, 0), (0, 0), (p, p), (p, p)), mode="edge"))
        return torch.nn.functional.pad(core.float(), (self.pad,) * 4, mode="replicate").to(x.dtype)

    def apply(self, x: torch.Tensor, top: torch.Tensor, left: torch.Tensor) -> torch.Tensor:
        return crop_at(self.padded(x), top, left, self.out_size)

    def eval_view(self, x: torch.Tensor) -> torch.Tensor:
        size = x.shape[-1]
        off = torch.full((x.shape[0],), center_offset(size, self.out_size), dtype=torch.long)
        return crop_at(x, off, off.clone(), self.out_size)


class RandomTranslate(ImageAugmentation):
    """RAD: paste the centre ``magnitude`` patch into a zero canvas of ``out_size`` at a random offset."""

    def __init__(self, out_size: int, magnitude: int | None = None, generator: torch.Generator | None = None,
                 buffer_size: int | None = None) -> None:
        super().__init__(generator)
        self.out_size = out_size
        self.magnitude = magnitude
        self.buffer_size = buffer_size
        """S of the authors' ELo buffer (``AugmentConfig.centre: elo-buffer``): the window is placed as their code
        places it (``elo_buffer_offset``); None: the centre window, offset floored."""

    def _patch(self, in_size: int) -> int:
        m = in_size if self.magnitude is None else self.magnitude
        _need(m <= in_size, f"translate patch {m} exceeds the stored frame size {in_size}")
        _need(m <= self.out_size, f"translate canvas {self.out_size} is smaller than the patch {m}")
        return m

    def output_size(self, in_size: int) -> int:
        self._patch(in_size)
        return self.out_size

    def sample_offsets(self, batch: int, in_size: int) -> tuple[torch.Tensor, torch.Tensor]:
        span = self.out_size - self._patch(in_size)
        return self._randint(0, span, batch), self._randint(0, span, batch)

    def apply(self, x: torch.Tensor, top: torch.Tensor, left: torch.Tensor) -> torch.Tensor:
        size = x.shape[-1]
        m = self._patch(size)
        c = center_offset(size, m)
        patch = x[:, :, c:c + m, c:c + m]
        batch, channels = x.shape[:2]
        out = torch.zeros((batch, channels, self.out_size, self.out_size), dtype=x.dtype, device=x.device)
        for i, (t, l) in enumerate(zip(top.tolist(), left.tolist(), strict=True)):
            out[i, :, t:t + m, l:l + m] = patch[i]
        return out

    def eval_view(self, x: torch.Tensor) -> torch.Tensor:
        size = x.shape[-1]
        off = torch.full((x.shape[0],), (self.out_size - self._patch(size)) // 2, dtype=torch.long)
        return self.apply(x, off, off.clone())


def _need(condition: bool, message: str) -> None:
    if not condition:
        raise ValueError(message)


def build_augmentation(cfg: AugmentConfig, generator: torch.Generator,
                       buffer_size: int | None = None) -> ImageAugmentation:
    """The one place where an AugmentConfig becomes a module. ``buffer_size``: S of the authors' ELo buffer
    (``elo_buffer_size`` of both views), used by a crop with ``centre: elo-buffer``."""
    aug: ImageAugmentation
    if cfg.kind == "none":
        aug = CenterCrop(cfg.out_size, generator)
    elif cfg.kind == "crop":
        aug = RandomCrop(cfg.out_size, cfg.magnitude, generator,
                         buffer_size if cfg.centre == "elo-buffer" else None)
    elif cfg.kind == "shift":
        aug = RandomShift(cfg.out_size, cfg.pad, generator)
    elif cfg.kind == "translate":
        aug = RandomTranslate(cfg.out_size, cfg.magnitude, generator)
    else:
        raise ValueError(f"unknown augmentation kind {cfg.kind!r}; use none, crop, shift or translate")
    aug.per_batch = cfg.per_batch
    return aug
