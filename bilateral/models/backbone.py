"""Stage one: hands ``(batch, frames, 90)`` from the upper body ``(batch, frames, 24)``.

``BilateralHandNetwork`` is the paper's full model (Fig. 2, stage one): body encoder → Bilateral
Hand Disentanglement (one MLP per hand) → SRM and TMM per hand → hand transformers whose keys and
values the body-specific transformer's queries attend (3 MHA) → merged two-hand MLP → decoder
(3 MHA) → one output layer per hand. ``BaselineHandNetwork`` is Table 4's baseline. Inputs and
outputs are standardised (``BilateralStats``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from bilateral.config import StageOneConfig
from bilateral.data import BODY_DIM, HAND_DIM, SINGLE_HAND_DIM
from bilateral.models.layers import mlp
from bilateral.models.memory import SpatialResidualMemory, TemporalMotionMemory
from bilateral.models.paired import PairedHands
from both2hands.models.layers import SinusoidalPositionalEncoding

__all__ = ["BaselineHandNetwork", "BilateralHandNetwork", "StageOneOutput", "build_stage_one"]

HANDS = ("left", "right")
_PAIRED_MAX_ROWS = 256
"""Frames (batch × frames) up to which inference pairs the hands. Pairing saves op overhead,
which dominates small batches (one 64-frame window: 12.7 instead of 13.8 ms CPU on one thread);
for larger ones the paired features outgrow the cache (16 windows: 10.9 instead of 9.5 ms)."""


@dataclass(frozen=True)
class StageOneOutput:
    """What stage one predicts.

    Attributes:
        hands: standardised two-hand axis-angle ``(batch, frames, 90)``, left then right.
        single_hand_features: ``F_SH`` ``(batch, frames, 2, dim)`` right after disentanglement
            (what ``L_dis`` constrains), or None for the baseline.
    """

    hands: torch.Tensor
    single_hand_features: torch.Tensor | None


def _encoder(config: StageOneConfig, layers: int) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(
        config.dim, config.heads, config.ff_dim, config.dropout, batch_first=True, norm_first=True
    )
    return nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)


def _attend(
    attention: nn.MultiheadAttention, query: torch.Tensor, context: torch.Tensor
) -> torch.Tensor:
    """Return ``attention(query, context, context)`` ``(batch, frames, dim)`` straight via SDPA.

    The same projections, scaled dot-product attention and dropout as ``nn.MultiheadAttention``
    (batch first, packed in-projection, no masks), whose fast path takes self-attention only:
    cross-attention went through its Python reference (argument checks, a copy of the key and
    value projections). ``query is context`` projects once (self-attention).
    """
    dim, heads = attention.embed_dim, attention.num_heads
    if query is context:
        projected = F.linear(query, attention.in_proj_weight, attention.in_proj_bias)
        queries, keys, values = projected.unflatten(-1, (3, heads, -1)).permute(2, 0, 3, 1, 4)
    else:
        weight_q, weight_kv = attention.in_proj_weight.split([dim, 2 * dim])
        bias_q, bias_kv = attention.in_proj_bias.split([dim, 2 * dim])
        queries = F.linear(query, weight_q, bias_q).unflatten(-1, (heads, -1)).transpose(1, 2)
        projected = F.linear(context, weight_kv, bias_kv)
        keys, values = projected.unflatten(-1, (2, heads, -1)).permute(2, 0, 3, 1, 4)
    dropout = attention.dropout if attention.training else 0.0
    attended = F.scaled_dot_product_attention(queries, keys, values, dropout_p=dropout)
    # Frames-major in memory, as nn.MultiheadAttention returns it: a dropout on the result
    # draws its mask in memory order, so the same seed then drops the same elements.
    attended = attention.out_proj(attended.permute(2, 0, 1, 3).flatten(2))
    return attended.transpose(0, 1)


def _decode(
    decoder: nn.TransformerDecoder, target: torch.Tensor, memory: torch.Tensor
) -> torch.Tensor:
    """Return ``decoder(target, memory)`` ``(batch, frames, dim)`` (norm-first layers, no masks).

    The layers' own modules in their own order (dropout included), with both attentions
    through ``_attend``. The ``nn.TransformerDecoder`` stays for its initialisation and its
    weight names (saved models load unchanged); its forward has no fast path.
    """
    for layer in decoder.layers:
        normed = layer.norm1(target)
        target = target + layer.dropout1(_attend(layer.self_attn, normed, normed))
        target = target + layer.dropout2(_attend(layer.multihead_attn, layer.norm2(target), memory))
        hidden = layer.dropout(layer.activation(layer.linear1(layer.norm3(target))))
        target = target + layer.dropout3(layer.linear2(hidden))
    return target


class _CrossAttention(nn.Module):
    """One MHA block: queries ``(batch, frames, dim)`` attend keys/values of another stream."""

    def __init__(self, config: StageOneConfig) -> None:
        super().__init__()
        self.norm_query = nn.LayerNorm(config.dim)
        self.norm_context = nn.LayerNorm(config.dim)
        self.attention = nn.MultiheadAttention(
            config.dim, config.heads, dropout=config.dropout, batch_first=True
        )
        self.norm_ff = nn.LayerNorm(config.dim)
        self.feed_forward = nn.Sequential(
            nn.Linear(config.dim, config.ff_dim),
            nn.GELU(),
            nn.Dropout(config.dropout),
            nn.Linear(config.ff_dim, config.dim),
        )

    def forward(self, query: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        """Return the updated queries ``(batch, frames, dim)``."""
        context = self.norm_context(context)
        query = query + _attend(self.attention, self.norm_query(query), context)
        return query + self.feed_forward(self.norm_ff(query))


class _HandBranch(nn.Module):
    """One hand transformer and the body→hand cross-attention stack over it (3 MHA)."""

    def __init__(self, config: StageOneConfig) -> None:
        super().__init__()
        self.hand_transformer = _encoder(config, config.hand_layers)
        self.cross = nn.ModuleList(_CrossAttention(config) for _ in range(config.cross_layers))

    def forward(self, body_queries: torch.Tensor, hand: torch.Tensor) -> torch.Tensor:
        """Return body queries ``(batch, frames, dim)`` that attended this hand's features."""
        keys_values = self.hand_transformer(hand)
        query = body_queries
        for block in self.cross:
            query = block(query, keys_values)
        return query


class BilateralHandNetwork(nn.Module):
    """The full stage-one network; every component follows a switch of ``StageOneConfig``."""

    def __init__(self, config: StageOneConfig, frames: int = 64) -> None:
        super().__init__()
        self.config = config
        dim = config.dim
        self.body_encoder = mlp(BODY_DIM, dim, dim)
        self.positions = SinusoidalPositionalEncoding(dim)
        self.disentangle = nn.ModuleList(mlp(dim, dim, dim) for _ in HANDS)
        memory = dict(momentum=config.memory_momentum, temperature=config.memory_temperature)
        self.srm = (
            nn.ModuleList(SpatialResidualMemory(dim, config.srm_slots, **memory) for _ in HANDS)
            if config.srm
            else None
        )
        self.tmm = (
            nn.ModuleList(
                TemporalMotionMemory(dim, frames, config.tmm_slots, **memory) for _ in HANDS
            )
            if config.tmm
            else None
        )
        self.body_transformer = _encoder(config, config.body_layers)
        # Shared weights (Table 4's †): one branch registered once (so the state dict has no
        # aliased tensors, which safetensors refuses) and used for both hands.
        self.hand_branches = nn.ModuleList(
            _HandBranch(config) for _ in range(1 if config.shared_hand_weights else len(HANDS))
        )
        self.merge = mlp(2 * dim, dim, dim)
        decoder_layer = nn.TransformerDecoderLayer(
            dim, config.heads, config.ff_dim, config.dropout, batch_first=True, norm_first=True
        )
        self.decoder = nn.TransformerDecoder(decoder_layer, config.decoder_layers)
        self.output_layers = nn.ModuleList(nn.Linear(dim, SINGLE_HAND_DIM) for _ in HANDS)
        self._paired: PairedHands | None = None  # stacked copies of the weights, for inference

    def _memories(self, hand: torch.Tensor, body: torch.Tensor, side: int) -> torch.Tensor:
        modules = [self.srm[side] if self.srm is not None else None]
        modules.append(self.tmm[side] if self.tmm is not None else None)
        if self.config.tmm_before_srm:
            modules.reverse()
        for module in modules:
            if module is not None:
                hand = module(hand, body)
        return hand

    def forward(self, body: torch.Tensor) -> StageOneOutput:
        """Return the hands of standardised upper-body windows ``(batch, frames, 24)``.

        In eval mode without autograd, for up to ``_PAIRED_MAX_ROWS`` frames in all, both hands'
        branches run as one batched pass (``PairedHands``, the same computation); otherwise one
        branch after the other.
        """
        if self._pairs_hands(body):
            return self._forward_paired(body)
        return self._forward_per_hand(body)

    def _pairs_hands(self, body: torch.Tensor) -> bool:
        """Return whether ``forward`` runs ``body`` ``(batch, frames, 24)`` on the paired path."""
        small = body.shape[0] * body.shape[1] <= _PAIRED_MAX_ROWS
        return small and not self.training and not torch.is_grad_enabled()

    def _forward_paired(self, body: torch.Tensor) -> StageOneOutput:
        if self._paired is None or not self._paired.is_current(self):
            self._paired = PairedHands(self)
        body_features = self.body_encoder(body)  # F_B
        body_queries = self.body_transformer(self.positions(body_features))
        single, branches = self._paired.branches(body_features, body_queries)
        decoded = _decode(self.decoder, self.merge(branches), body_queries)
        return StageOneOutput(hands=self._paired.output(decoded), single_hand_features=single)

    def _forward_per_hand(self, body: torch.Tensor) -> StageOneOutput:
        body_features = self.body_encoder(body)  # F_B
        single = torch.stack([mlp(body_features) for mlp in self.disentangle], dim=2)  # F_SH
        body_queries = self.body_transformer(self.positions(body_features))
        branches = []
        for side in range(len(HANDS)):
            branch = self.hand_branches[side % len(self.hand_branches)]
            hand = self._memories(single[:, :, side], body_features, side)
            branches.append(branch(body_queries, self.positions(hand)))
        merged = self.merge(torch.cat(branches, dim=-1))
        decoded = _decode(self.decoder, merged, body_queries)
        hands = torch.cat([layer(decoded) for layer in self.output_layers], dim=-1)
        return StageOneOutput(hands=hands, single_hand_features=single)


class BaselineHandNetwork(nn.Module):
    """Table 4's baseline: body encoder → transformer encoder → output layer, no hand branches.

    Its depth is the full model's ``body_layers + decoder_layers`` self-attention layers.
    """

    def __init__(self, config: StageOneConfig, frames: int = 64) -> None:
        super().__init__()
        self.config = config
        self.body_encoder = mlp(BODY_DIM, config.dim, config.dim)
        self.positions = SinusoidalPositionalEncoding(config.dim)
        self.transformer = _encoder(config, config.body_layers + config.decoder_layers)
        self.output_layer = nn.Linear(config.dim, HAND_DIM)

    def forward(self, body: torch.Tensor) -> StageOneOutput:
        """Return the hands of standardised upper-body windows ``(batch, frames, 24)``."""
        features = self.transformer(self.positions(self.body_encoder(body)))
        return StageOneOutput(hands=self.output_layer(features), single_hand_features=None)


def build_stage_one(config: StageOneConfig, frames: int = 64) -> nn.Module:
    """Return the stage-one network ``config.variant`` names."""
    if config.variant == "baseline":
        return BaselineHandNetwork(config, frames)
    return BilateralHandNetwork(config, frames)
