"""The Atari augmentation: crop 80, replication pad to 88, crop 84."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from sslrl_core.rainbow.augment import CropPadCrop


def _reference(image: np.ndarray, t1: int, l1: int, t2: int, l2: int, crop: int, pad: int) -> np.ndarray:
    size = image.shape[-1]
    first = image[:, t1:t1 + crop, l1:l1 + crop]
    padded = np.pad(first, ((0, 0), (pad, pad), (pad, pad)), mode="edge")
    return padded[:, t2:t2 + size, l2:l2 + size]


def test_output_is_some_crop_pad_crop_of_the_input():
    gen = torch.Generator().manual_seed(0)
    aug = CropPadCrop(80, 4, per_sample=True, generator=gen)
    x = torch.randint(0, 256, (3, 4, 84, 84), dtype=torch.uint8)
    out = aug(x)
    assert out.shape == x.shape and out.dtype == torch.uint8
    for i in range(3):
        image = x[i].numpy()
        offsets = itertools.product(range(5), repeat=4)  # both crops leave 4 px of slack per axis
        matches = [o for o in offsets if np.array_equal(_reference(image, *o, 80, 4), out[i].numpy())]
        assert matches, f"sample {i} is not a crop-pad-crop of its input"


def test_batchwise_mode_uses_one_offset_for_the_batch_and_per_sample_mode_does_not():
    x = torch.randint(0, 256, (1, 1, 84, 84), dtype=torch.uint8).repeat(16, 1, 1, 1)
    shared = CropPadCrop(80, 4, per_sample=False, generator=torch.Generator().manual_seed(1))(x)
    assert all(torch.equal(shared[0], shared[i]) for i in range(16))
    own = CropPadCrop(80, 4, per_sample=True, generator=torch.Generator().manual_seed(1))(x)
    assert not all(torch.equal(own[0], own[i]) for i in range(16))


def test_views_are_reproducible_and_sizes_are_checked():
    x = torch.randint(0, 256, (4, 4, 84, 84), dtype=torch.uint8)
    a = CropPadCrop(generator=torch.Generator().manual_seed(5))(x)
    b = CropPadCrop(generator=torch.Generator().manual_seed(5))(x)
    assert torch.equal(a, b)
    with pytest.raises(ValueError, match="aug_crop"):
        CropPadCrop(80, 4)(torch.zeros(1, 4, 40, 40, dtype=torch.uint8))
