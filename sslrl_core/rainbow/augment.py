"""The Atari augmentation of the paper's table: random crop 80, replication pad to 88, random crop 84.

Composed from the shared modules: ``RandomCrop`` for both crops and ``RandomShift``'s replicate padding.
The output has the input's size. ``per_sample=False`` draws one pair of offsets for the whole batch, as the
authors' elo-rainbow code does with torchvision's RandomCrop; the default draws them per sample (CURL's
Atari augmentation, which the paper says it uses).
"""

from __future__ import annotations

import torch
from torch import nn

from sslrl_core.augment import RandomCrop, RandomShift


class CropPadCrop(nn.Module):
    def __init__(self, crop: int = 80, pad: int = 4, per_sample: bool = True,
                 generator: torch.Generator | None = None) -> None:
        super().__init__()
        if crop < 1 or pad < 0:
            raise ValueError(f"crop must be >= 1 and pad >= 0, got {crop} and {pad}")
        self.crop = crop
        self.pad = pad
        self.per_sample = per_sample
        self.generator = generator if generator is not None else torch.Generator().manual_seed(0)
        self.first = RandomCrop(crop, None, self.generator)
        self.padder = RandomShift(crop, pad, self.generator)

    def check_size(self, size: int) -> None:
        if not self.crop <= size <= self.crop + 2 * self.pad:
            raise ValueError(f"the Atari augmentation needs crop <= frame size <= crop + 2 * pad; got crop "
                             f"{self.crop}, pad {self.pad}, frames of {size} px (set rainbow.aug_crop)")

    def _offsets(self, crop: RandomCrop, batch: int, size: int) -> tuple[torch.Tensor, torch.Tensor]:
        if self.per_sample:
            return crop.sample_offsets(batch, size)
        top, left = crop.sample_offsets(1, size)
        return top.expand(batch), left.expand(batch)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """uint8 (B, C, S, S) -> uint8 (B, C, S, S)."""
        size = x.shape[-1]
        self.check_size(size)
        cropped = self.first.apply(x, *self._offsets(self.first, x.shape[0], size))
        padded = self.padder.padded(cropped)
        second = RandomCrop(size, None, self.generator)
        return second.apply(padded, *self._offsets(second, x.shape[0], padded.shape[-1]))
