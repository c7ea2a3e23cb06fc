from __future__ import annotations

import pytest
import torch

from sslrl_core.augment import CenterCrop, RandomCrop, RandomShift, RandomTranslate, build_augmentation
from sslrl_core.config import AugmentConfig

DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])


def _batch(b=16, c=9, s=100, device="cpu"):
    return torch.randint(0, 256, (b, c, s, s), dtype=torch.uint8, generator=torch.Generator().manual_seed(0)).to(device)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("magnitude", [100, 88, 84])
def test_random_crop_is_a_subimage_at_the_drawn_offsets(device, magnitude):
    x = _batch(device=device)
    aug = RandomCrop(84, magnitude, torch.Generator().manual_seed(1))
    y, (top, left) = aug(x, return_offsets=True)
    assert y.shape == (16, 9, 84, 84) and y.dtype == torch.uint8 and y.device == x.device
    lo = (100 - magnitude) // 2
    assert int(top.min()) >= lo and int(top.max()) <= lo + magnitude - 84
    for i in range(16):
        t, l = int(top[i]), int(left[i])
        assert torch.equal(y[i], x[i, :, t:t + 84, l:l + 84])
    if magnitude > 84:
        assert len(set(zip(top.tolist(), left.tolist(), strict=True))) > 1  # per sample, not one offset per batch


def test_random_crop_reaches_every_offset():
    aug = RandomCrop(84, 88, torch.Generator().manual_seed(0))
    top, _ = aug.sample_offsets(4000, 100)
    assert set(top.tolist()) == set(range(6, 11))  # centre 88 window of 100: offsets 6..10 inclusive


def test_crop_refuses_a_magnitude_larger_than_the_frame():
    with pytest.raises(ValueError, match="exceeds the stored frame size"):
        RandomCrop(84, 116)(_batch())


@pytest.mark.parametrize("device", DEVICES)
def test_random_shift_pads_by_replication(device):
    x = _batch(device=device)
    aug = RandomShift(84, pad=4, generator=torch.Generator().manual_seed(2))
    y, (top, left) = aug(x, return_offsets=True)
    core = x[:, :, 8:92, 8:92]
    padded = torch.nn.functional.pad(core.float(), (4, 4, 4, 4), mode="replicate").to(torch.uint8)
    for i in range(16):
        t, l = int(top[i]), int(left[i])
        assert torch.equal(y[i], padded[i, :, t:t + 84, l:l + 84])
    assert torch.equal(aug.eval_view(x), core)


@pytest.mark.parametrize("device", DEVICES)
def test_random_translate_pastes_into_a_zero_canvas(device):
    x = _batch(s=100, device=device)
    aug = RandomTranslate(108, 100, torch.Generator().manual_seed(3))
    y, (top, left) = aug(x, return_offsets=True)
    assert y.shape == (16, 9, 108, 108)
    for i in range(16):
        t, l = int(top[i]), int(left[i])
        assert torch.equal(y[i, :, t:t + 100, l:l + 100], x[i])
        mask = torch.ones(108, 108, dtype=torch.bool, device=y.device)
        mask[t:t + 100, l:l + 100] = False
        assert int(y[i][:, mask].abs().sum()) == 0


def test_eval_views_are_centred_and_deterministic():
    x = _batch()
    for aug in (CenterCrop(84), RandomCrop(84, 100), RandomShift(84)):
        assert torch.equal(aug.eval_view(x), x[:, :, 8:92, 8:92])


def test_build_augmentation_rejects_unknown_kinds():
    with pytest.raises(ValueError, match="unknown augmentation"):
        build_augmentation(AugmentConfig(kind="rotate"), torch.Generator())
