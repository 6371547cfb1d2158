"""Building blocks shared by the denoisers and the blender."""

from __future__ import annotations

import math

import torch
from torch import nn

__all__ = [
    "SIZE_LIMITS",
    "SinusoidalPositionalEncoding",
    "TimestepEmbedding",
    "check_sizes",
    "decoder_inference",
    "sinusoidal_embedding",
]

SIZE_LIMITS: dict[str, tuple[int, int]] = {
    "hand_joints": (1, 64),
    "feature_dim": (1, 64),
    "body_joints": (0, 64),
    "text_dim": (0, 8192),
    "text_tokens": (0, 1024),
    "text_layers": (0, 64),
    "hand_text_layers": (0, 64),
    "frames_per_token": (1, 64),
    "output_smoothing": (0, 63),
    "timing_bins": (0, 300),
    "latent_dim": (1, 8192),
    "num_layers": (1, 64),
    "num_heads": (1, 256),
    "ff_dim": (1, 65536),
    "max_frames": (1, 100_000),
}
"""The range (inclusive) of each network size a config may give: a model folder that asks for
more is refused before anything is built, so a tampered ``config.json`` cannot allocate without
bound."""


def check_sizes(config: object, names: tuple[str, ...]) -> None:
    """Raise ``ValueError`` naming the first field of ``names`` that is not an int in its
    ``SIZE_LIMITS`` range."""
    for name in names:
        value = getattr(config, name)
        low, high = SIZE_LIMITS[name]
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise ValueError(f"{name} must be an integer from {low} to {high}, got {value!r}.")


def sinusoidal_embedding(
    positions: torch.Tensor, dim: int, max_period: float = 10000.0
) -> torch.Tensor:
    """Return ``(*positions.shape, dim)`` sin/cos features of ``positions`` (Vaswani et al. 2017)."""
    half = dim // 2
    frequencies = torch.exp(
        -math.log(max_period)
        * torch.arange(half, dtype=torch.float32, device=positions.device)
        / half
    )
    angles = positions.float()[..., None] * frequencies
    embedding = torch.cat((torch.sin(angles), torch.cos(angles)), dim=-1)
    if dim % 2:
        embedding = nn.functional.pad(embedding, (0, 1))
    return embedding


class SinusoidalPositionalEncoding(nn.Module):
    """Adds fixed sinusoidal position features to a sequence ``(batch, length, dim)``."""

    def __init__(self, dim: int, max_length: int = 4096) -> None:
        super().__init__()
        table = sinusoidal_embedding(torch.arange(max_length), dim)
        self.register_buffer("table", table, persistent=False)

    def rows(self, length: int, dtype: torch.dtype) -> torch.Tensor:
        """Return the first ``length`` position features ``(length, dim)`` in ``dtype``."""
        if length > self.table.shape[0]:
            raise ValueError(
                f"Sequence of {length} tokens exceeds the positional table ({self.table.shape[0]})."
            )
        return self.table[:length].to(dtype)

    def forward(self, sequence: torch.Tensor) -> torch.Tensor:
        """Return ``sequence + PE[:length]`` ``(batch, length, dim)``."""
        return sequence + self.rows(sequence.shape[1], sequence.dtype)


class TimestepEmbedding(nn.Module):
    """Maps diffusion timesteps ``(batch,)`` to ``(batch, dim)``: sinusoid → MLP (as MDM)."""

    def __init__(self, dim: int, frequency_dim: int = 64) -> None:
        super().__init__()
        self.frequency_dim = frequency_dim
        self.mlp = nn.Sequential(nn.Linear(frequency_dim, dim), nn.SiLU(), nn.Linear(dim, dim))

    def forward(self, timesteps: torch.Tensor) -> torch.Tensor:
        """Return the timestep embedding ``(batch, dim)``."""
        return self.mlp(sinusoidal_embedding(timesteps, self.frequency_dim))


def _attention(
    module: nn.MultiheadAttention,
    queries: torch.Tensor,
    keys: torch.Tensor,
    key_padding_mask: torch.Tensor | None,
) -> torch.Tensor:
    """Return ``module``'s attention of ``queries`` over ``keys`` (= values) with its own weights,
    through ``scaled_dot_product_attention``; ``key_padding_mask`` is True at keys to ignore."""
    batch, length, width = queries.shape
    heads = module.num_heads
    weight, bias = module.in_proj_weight, module.in_proj_bias

    def split(x: torch.Tensor, rows: slice) -> torch.Tensor:
        projected = nn.functional.linear(x, weight[rows], bias[rows])
        return projected.unflatten(-1, (-1, heads, width // heads)).permute(2, 0, 3, 1, 4)

    if keys is queries:
        q, k, v = split(queries, slice(None))
    else:
        (q,) = split(queries, slice(0, width))
        k, v = split(keys, slice(width, None))
    mask = None if key_padding_mask is None else ~key_padding_mask[:, None, None, :]
    attended = nn.functional.scaled_dot_product_attention(q, k, v, attn_mask=mask)
    return module.out_proj(attended.transpose(1, 2).reshape(batch, length, width))


def decoder_inference(
    decoder: nn.TransformerDecoder,
    sequence: torch.Tensor,
    memory: torch.Tensor,
    padding_mask: torch.Tensor | None,
    memory_padding_mask: torch.Tensor | None,
) -> torch.Tensor:
    """Return ``decoder(sequence, memory, ...)`` in eval mode, computed with
    ``scaled_dot_product_attention`` (1.45–1.64× faster at one CPU thread than
    ``nn.MultiheadAttention``'s path in ``scripts/bench_text_decoder.py``; same weights, same
    result up to float rounding).

    For batch-first post-norm layers without dropout (eval), as ``HandDenoiser`` builds them. Rows at
    padded positions of ``sequence`` are computed too (and ignored by the caller); every row
    must have at least one unmasked key, which the denoiser's prefix token and null word ensure.
    """
    for layer in decoder.layers:
        if layer.norm_first or not layer.self_attn.batch_first:
            raise ValueError("decoder_inference needs batch-first post-norm decoder layers.")
        if layer.self_attn.in_proj_weight is None or layer.multihead_attn.in_proj_weight is None:
            raise ValueError("decoder_inference needs attention with one input projection.")
        x = layer.norm1(sequence + _attention(layer.self_attn, sequence, sequence, padding_mask))
        x = layer.norm2(x + _attention(layer.multihead_attn, x, memory, memory_padding_mask))
        sequence = layer.norm3(x + layer.linear2(layer.activation(layer.linear1(x))))
    if decoder.norm is not None:
        sequence = decoder.norm(sequence)
    return sequence
