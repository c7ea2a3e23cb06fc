"""Noisy layers, the data-efficient encoder and the dueling C51 head."""

from __future__ import annotations

import torch

from sslrl_core.rainbow.networks import DataEfficientEncoder, NoisyLinear, RainbowNetwork


def test_noisy_layer_changes_only_on_reset_and_eval_is_deterministic():
    gen = torch.Generator().manual_seed(0)
    layer = NoisyLinear(8, 5, std_init=0.5)
    layer.reset_noise(gen)
    x = torch.randn(3, 8)
    first, again = layer(x), layer(x)
    torch.testing.assert_close(first, again)  # same noise between calls
    layer.reset_noise(gen)
    assert not torch.allclose(layer(x), first)  # new noise, new output
    layer.eval()
    mean = layer(x)
    layer.reset_noise(gen)
    torch.testing.assert_close(layer(x), mean)  # eval ignores the noise ...
    torch.testing.assert_close(mean, x @ layer.weight_mu.T + layer.bias_mu)  # ... and uses mu alone


def test_noise_is_reproducible_from_its_generator():
    a, b = NoisyLinear(4, 3), NoisyLinear(4, 3)
    b.load_state_dict(a.state_dict())
    a.reset_noise(torch.Generator().manual_seed(7))
    b.reset_noise(torch.Generator().manual_seed(7))
    torch.testing.assert_close(a.weight_epsilon, b.weight_epsilon)


def test_encoder_gives_576_features_on_84_pixel_frames():
    encoder = DataEfficientEncoder((4, 84, 84))
    assert encoder.repr_dim == 576 and encoder.out_shape == (64, 3, 3)
    frames = torch.randint(0, 256, (2, 4, 84, 84), dtype=torch.uint8)
    torch.testing.assert_close(encoder(frames), encoder(frames.float() / 255.0))


def test_dueling_head_gives_distributions_per_action_and_resamples_noise():
    net = RainbowNetwork((4, 40, 40), num_actions=6, atoms=11, hidden_dim=16)
    x = torch.rand(3, 4, 40, 40)
    probs = net(x)
    assert probs.shape == (3, 6, 11)
    torch.testing.assert_close(probs.sum(-1), torch.ones(3, 6))
    torch.testing.assert_close(net(x, log=True).exp(), probs)
    net.reset_noise(torch.Generator().manual_seed(1))
    assert not torch.allclose(net(x), probs)
    assert len(net.noisy_layers()) == 4
