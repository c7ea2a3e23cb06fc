"""Reconstruction: SAC+AE with the RAE regularisation on augmented input, and its masked variant (MAE)."""

from __future__ import annotations

import torch
from torch import nn

from sslrl_core.encoder import weight_init
from sslrl_core.losses.base import LossSpec, SSLContext, SSLLoss


def _conv_sizes(size: int, num_layers: int) -> list[int]:
    sizes = [(size - 3) // 2 + 1]
    for _ in range(num_layers - 1):
        sizes.append(sizes[-1] - 2)
    return sizes


class PixelDecoder(nn.Module):
    """SAC-AE's decoder: fc to the last conv map, then one transposed conv per encoder conv."""

    def __init__(self, repr_dim: int, obs_shape: tuple[int, int, int], num_layers: int = 4,
                 num_filters: int = 32) -> None:
        super().__init__()
        channels, height, _ = obs_shape
        self.map_size = _conv_sizes(height, num_layers)[-1]
        self.num_filters = num_filters
        self.fc = nn.Linear(repr_dim, num_filters * self.map_size ** 2)
        deconvs: list[nn.Module] = []
        for _ in range(num_layers - 1):
            deconvs += [nn.ConvTranspose2d(num_filters, num_filters, 3, stride=1), nn.ReLU()]
        deconvs.append(nn.ConvTranspose2d(num_filters, channels, 3, stride=2, output_padding=1))
        self.deconvs = nn.Sequential(*deconvs)
        self.apply(weight_init)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        h = torch.relu(self.fc(z)).view(-1, self.num_filters, self.map_size, self.map_size)
        return self.deconvs(h)


def quantised_target(images: torch.Tensor, bits: int = 5) -> torch.Tensor:
    """SAC-AE's target: 5-bit quantisation of [0, 1] pixels, uniform dequantisation noise, centred at 0."""
    bins = 2 ** bits
    x = torch.floor(images * 255.0 / 2 ** (8 - bits)) / bins
    return x + torch.rand_like(x) / bins - 0.5


class AutoEncoder(SSLLoss):
    """Reconstruct both augmented views; MSE plus RAE's latent penalty lambda * mean(0.5 ||z||^2)."""

    name = "ae"
    summary = "SAC+AE reconstruction of augmented views (RAE regularisation)"

    def __init__(self, spec: LossSpec, latent_lambda: float = 1e-6, num_layers: int = 4, num_filters: int = 32,
                 bits: int = 5) -> None:
        super().__init__(spec)
        self.decoder = PixelDecoder(spec.repr_dim, spec.obs_shape, num_layers, num_filters)
        self.latent_lambda = latent_lambda
        self.bits = bits

    def inputs(self, ctx: SSLContext) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """(latents, target images, mask of pixels that count or None)."""
        images = torch.cat([ctx.image("obs_rl"), ctx.image("obs_ssl")])
        return torch.cat([ctx.z("obs_rl"), ctx.z("obs_ssl")]), images, None

    def forward(self, ctx: SSLContext) -> dict[str, torch.Tensor]:
        z, images, mask = self.inputs(ctx)
        recon = self.decoder(z)
        # A decoder output smaller than the input is compared with the input's upper-left crop (paper).
        h, w = recon.shape[-2:]
        target = quantised_target(images[..., :h, :w], self.bits)
        error = (recon - target).pow(2)
        if mask is None:
            rec_loss = error.mean()
        else:
            mask = mask[..., :h, :w].expand_as(error)
            rec_loss = (error * mask).sum() / mask.sum().clamp_min(1.0)
        latent = (0.5 * z.pow(2).sum(1)).mean()
        return {"loss": rec_loss + self.latent_lambda * latent, "reconstruction": rec_loss.detach()}


class MaskedAutoEncoder(AutoEncoder):
    """MAE for CNNs: 50 % of the 4x4 patches are zeroed at the input; only they count in the loss."""

    name = "mae"
    summary = "SAC+MAE: 50% of 4x4 patches masked, loss on masked patches"

    def __init__(self, spec: LossSpec, patch_size: int = 4, mask_ratio: float = 0.5, **kwargs) -> None:
        super().__init__(spec, **kwargs)
        if not 0.0 < mask_ratio < 1.0:
            raise ValueError(f"mask_ratio must be in (0, 1), got {mask_ratio}")
        self.patch_size = patch_size
        self.mask_ratio = mask_ratio

    def patch_mask(self, batch: int, size: int, device: torch.device) -> torch.Tensor:
        """(B, 1, H, W) float mask, 1 on masked patches: exactly round(ratio * patches) per sample."""
        grid = -(-size // self.patch_size)
        patches = grid * grid
        masked = int(round(self.mask_ratio * patches))
        order = torch.rand(batch, patches, device=device).argsort(dim=1)
        flat = torch.zeros(batch, patches, device=device)
        flat.scatter_(1, order[:, :masked], 1.0)
        mask = flat.view(batch, 1, grid, grid)
        mask = mask.repeat_interleave(self.patch_size, 2).repeat_interleave(self.patch_size, 3)
        return mask[..., :size, :size]

    def inputs(self, ctx: SSLContext):
        images = torch.cat([ctx.image("obs_rl"), ctx.image("obs_ssl")])
        mask = self.patch_mask(images.shape[0], images.shape[-1], images.device)
        z = ctx.encoder(images * (1.0 - mask))
        return z, images, mask
