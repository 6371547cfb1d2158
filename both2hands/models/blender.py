"""The cross-attention hand blender of BOTH2Hands (§4.3, eqs. 10–12).

Two hand streams, body-branch hands ``X_B`` and projected text-branch hands ``X_T``, are embedded
into one latent space (shared embedding, sinusoidal positions). The query stream starts as the
body hands; layer 1 attends to the text hands (eq. 10), layer 2 to the body hands (eq. 11), and
the key/value source keeps swapping layer after layer (eq. 12). Each block is cross-attention
followed by a feed-forward network, with residuals and layer norms. Every layer is used (the
official code leaves its 4th layer out).

Beyond the paper, ``residual="text"`` makes the blender predict a correction to ``X_T``: its
output layer starts at zero, so an untrained blender returns the text-branch hands and training
only has to learn what the body branch adds (docs/paper-vs-code.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from einops import rearrange
from torch import nn

from both2hands.models.layers import SIZE_LIMITS, SinusoidalPositionalEncoding, check_sizes

__all__ = ["RESIDUALS", "BlenderConfig", "CrossAttentionBlender"]

RESIDUALS = ("none", "text")


@dataclass(frozen=True)
class BlenderConfig:
    """Sizes of the blender (paper: 4 layers, width 512, 4 heads)."""

    hand_joints: int = 30
    feature_dim: int = 9
    latent_dim: int = 512
    num_layers: int = 4
    num_heads: int = 4
    ff_dim: int = 1024
    dropout: float = 0.1
    max_frames: int = 1024
    residual: str = "none"
    """``"none"``: the paper's blender, whose output is decoded from the latent stream alone.
    ``"text"``: the output is ``X_T`` plus the decoded latent stream (a zero-initialised
    correction), so the blender starts from the text-branch hands."""

    def __post_init__(self) -> None:
        check_sizes(self, tuple(name for name in SIZE_LIMITS if hasattr(self, name)))
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout}.")
        if self.residual not in RESIDUALS:
            raise ValueError(
                f"blender residual must be one of {', '.join(RESIDUALS)}, got {self.residual!r}."
            )
        if self.latent_dim % self.num_heads:
            raise ValueError(
                f"latent_dim {self.latent_dim} is not divisible by num_heads {self.num_heads}."
            )


class _CrossAttentionBlock(nn.Module):
    def __init__(self, config: BlenderConfig) -> None:
        super().__init__()
        self.attention = nn.MultiheadAttention(
            config.latent_dim, config.num_heads, dropout=config.dropout, batch_first=True
        )
        self.attention_norm = nn.LayerNorm(config.latent_dim)
        self.feed_forward = nn.Sequential(
            nn.Linear(config.latent_dim, config.ff_dim),
            nn.GELU(),
            nn.Dropout(config.dropout),
            nn.Linear(config.ff_dim, config.latent_dim),
        )
        self.feed_forward_norm = nn.LayerNorm(config.latent_dim)
        self.dropout = nn.Dropout(config.dropout)

    def forward(
        self, query: torch.Tensor, context: torch.Tensor, padding_mask: torch.Tensor | None
    ) -> torch.Tensor:
        attended, _ = self.attention(
            query, context, context, key_padding_mask=padding_mask, need_weights=False
        )
        hidden = self.attention_norm(query + self.dropout(attended))
        return self.feed_forward_norm(hidden + self.dropout(self.feed_forward(hidden)))


class CrossAttentionBlender(nn.Module):
    """Blends body-branch and text-branch hands into one hand motion ``(batch, frames, 30, 9)``."""

    def __init__(self, config: BlenderConfig) -> None:
        super().__init__()
        self.config = config
        width = config.hand_joints * config.feature_dim
        self.embedding = nn.Linear(width, config.latent_dim)
        self.positional_encoding = SinusoidalPositionalEncoding(
            config.latent_dim, config.max_frames
        )
        self.blocks = nn.ModuleList(_CrossAttentionBlock(config) for _ in range(config.num_layers))
        self.output = nn.Linear(config.latent_dim, width)
        if config.residual == "text":
            nn.init.zeros_(self.output.weight)
            nn.init.zeros_(self.output.bias)

    def _embed(self, hands: torch.Tensor) -> torch.Tensor:
        return self.positional_encoding(self.embedding(rearrange(hands, "b t j f -> b t (j f)")))

    def forward(
        self,
        hands_body: torch.Tensor,
        hands_text: torch.Tensor,
        padding_mask: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Return blended hands ``(batch, frames, 30, 9)``.

        Args:
            hands_body: ``X_B`` ``(batch, frames, 30, 9)`` from the body branch.
            hands_text: ``X_T`` ``(batch, frames, 30, 9)``, text-branch hands projected onto the body.
            padding_mask: ``(batch, frames)`` True where a frame is padding.
        """
        if hands_body.shape != hands_text.shape:
            raise ValueError(
                f"hands_body {tuple(hands_body.shape)} and hands_text {tuple(hands_text.shape)} differ."
            )
        body, text = self._embed(hands_body), self._embed(hands_text)
        hidden = body
        for index, block in enumerate(self.blocks):
            # Layer 1 (index 0) attends to the text hands, layer 2 to the body hands, and so on.
            hidden = block(hidden, text if index % 2 == 0 else body, padding_mask)
        blended = rearrange(self.output(hidden), "b t (j f) -> b t j f", j=self.config.hand_joints)
        return blended + hands_text if self.config.residual == "text" else blended
