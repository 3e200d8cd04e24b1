"""A test-only PyTorch statement of T2M-GPT's VQ-VAE layout (its module tree and tensor names), written from the
architecture: encoder conv k3, ReLU, per level [conv k4 s2 p1, residual stack], conv k3; decoder conv k3, ReLU,
per level [residual stack, nearest x2, conv k3], conv k3, ReLU, conv k3; a residual block is
x + conv_k1(relu(conv_k3_dilated(relu(x)))) with dilations growth**b applied largest first; nearest-code
quantization with one codebook [C, d]."""

from __future__ import annotations

import torch
from torch import nn


class ResidualBlock(nn.Module):
    def __init__(self, width: int, dilation: int):
        super().__init__()
        self.conv1 = nn.Conv1d(width, width, 3, 1, dilation, dilation)
        self.conv2 = nn.Conv1d(width, width, 1, 1, 0)

    def forward(self, x):
        return x + self.conv2(torch.relu(self.conv1(torch.relu(x))))


class ResidualStack(nn.Module):
    def __init__(self, width: int, depth: int, growth: int):
        super().__init__()
        self.model = nn.Sequential(*[ResidualBlock(width, growth ** b) for b in reversed(range(depth))])

    def forward(self, x):
        return self.model(x)


class Encoder(nn.Module):
    def __init__(self, input_dim, width, code_dim, levels, depth, growth):
        super().__init__()
        layers = [nn.Conv1d(input_dim, width, 3, 1, 1), nn.ReLU()]
        layers += [nn.Sequential(nn.Conv1d(width, width, 4, 2, 1), ResidualStack(width, depth, growth))
                   for _ in range(levels)]
        layers.append(nn.Conv1d(width, code_dim, 3, 1, 1))
        self.model = nn.Sequential(*layers)

    def forward(self, x):
        return self.model(x)


class Decoder(nn.Module):
    def __init__(self, input_dim, width, code_dim, levels, depth, growth):
        super().__init__()
        layers = [nn.Conv1d(code_dim, width, 3, 1, 1), nn.ReLU()]
        layers += [nn.Sequential(ResidualStack(width, depth, growth), nn.Upsample(scale_factor=2, mode="nearest"),
                                 nn.Conv1d(width, width, 3, 1, 1)) for _ in range(levels)]
        layers += [nn.Conv1d(width, width, 3, 1, 1), nn.ReLU(), nn.Conv1d(width, input_dim, 3, 1, 1)]
        self.model = nn.Sequential(*layers)

    def forward(self, x):
        return self.model(x)


class Quantizer(nn.Module):
    def __init__(self, codebook_size: int, code_dim: int):
        super().__init__()
        self.register_buffer("codebook", torch.randn(codebook_size, code_dim))
        self.register_buffer("code_sum", self.codebook.clone())
        self.register_buffer("code_count", torch.ones(codebook_size))

    def codes(self, latents):  # [B, d, T] -> [B, T]
        flat = latents.permute(0, 2, 1)
        distances = (flat.pow(2).sum(-1, keepdim=True) - 2 * flat @ self.codebook.T
                     + self.codebook.pow(2).sum(-1)[None, None])
        return distances.argmin(-1)


class VQVAE(nn.Module):
    def __init__(self, input_dim=263, width=512, code_dim=512, codebook_size=512, levels=2, depth=3, growth=3):
        super().__init__()
        self.encoder = Encoder(input_dim, width, code_dim, levels, depth, growth)
        self.decoder = Decoder(input_dim, width, code_dim, levels, depth, growth)
        self.quantizer = Quantizer(codebook_size, code_dim)

    def encode(self, motion):  # [B, T, D] -> codes [B, T / 2**levels]
        return self.quantizer.codes(self.encoder(motion.permute(0, 2, 1)))

    def decode(self, codes):  # [B, S] -> [B, S * 2**levels, D]
        latents = self.quantizer.codebook[codes].permute(0, 2, 1)
        return self.decoder(latents).permute(0, 2, 1)


class HumanVQVAE(nn.Module):
    """The wrapper whose state dict T2M-GPT saves as {'net': ...}: every tensor under 'vqvae.'."""

    def __init__(self, **shape):
        super().__init__()
        self.vqvae = VQVAE(**shape)
