"""Stage one's inference path: both hands' branches in one batched pass.

The left and right branches (disentanglement MLP, SRM, TMM, hand transformer, 3 cross-attention
MHA) have the same shapes and, during inference, no dependency on each other, so their weights
are stacked on a leading ``hand`` axis and every linear layer of both becomes one ``baddbmm``.
Features are ``(hands, rows, dim)`` with ``rows = batch × frames``; attention sees the hands as
``2 × batch`` sequences. Same weights, same operations in the same order as the per-hand path
(sums may run in another order: results agree to float32 rounding, ~1e-6). Without autograd
only: the stacked weights are detached copies, rebuilt whenever a source tensor is replaced or
changed in place.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from bilateral.models.memory import TemporalMotionMemory, spatial_dependency

__all__ = ["PairedHands"]


@dataclass(frozen=True)
class _Linear:
    """Stacked ``nn.Linear`` layers: ``weight`` ``(hands, in, out)``, ``bias`` ``(hands, 1, out)``."""

    weight: torch.Tensor
    bias: torch.Tensor

    def __call__(self, features: torch.Tensor) -> torch.Tensor:
        """Return ``features @ W + b`` ``(hands, rows, out)`` of ``(hands, rows, in)``."""
        return torch.baddbmm(self.bias, features, self.weight)


@dataclass(frozen=True)
class _LayerNorm:
    """Stacked ``nn.LayerNorm``: ``weight`` and ``bias`` ``(hands, 1, dim)``."""

    weight: torch.Tensor
    bias: torch.Tensor
    eps: float

    def __call__(self, features: torch.Tensor) -> torch.Tensor:
        """Return the normalised ``features`` ``(hands, rows, dim)``."""
        normed = F.layer_norm(features, features.shape[-1:], eps=self.eps)
        return torch.addcmul(self.bias, normed, self.weight)


@dataclass(frozen=True)
class _Attention:
    """Stacked ``nn.MultiheadAttention`` (packed in-projection, batch first, no masks)."""

    query: _Linear
    key_value: _Linear
    output: _Linear
    heads: int

    def __call__(self, query: torch.Tensor, context: torch.Tensor, batch: int) -> torch.Tensor:
        """Return the attended queries ``(hands, rows, dim)`` of ``query`` and ``context``
        ``(hands, batch × frames, dim)``."""
        hands, rows, dim = query.shape
        frames = rows // batch
        queries = self.query(query).view(hands * batch, frames, self.heads, -1).transpose(1, 2)
        keys, values = (
            self.key_value(context)
            .view(hands * batch, frames, 2, self.heads, -1)
            .permute(2, 0, 3, 1, 4)
        )
        attended = F.scaled_dot_product_attention(queries, keys, values)
        return self.output(attended.transpose(1, 2).reshape(hands, rows, dim))


@dataclass(frozen=True)
class _EncoderLayer:
    """Stacked norm-first ``nn.TransformerEncoderLayer`` (self-attention, feed-forward)."""

    norm_attention: _LayerNorm
    attention: _Attention
    norm_feed_forward: _LayerNorm
    hidden: _Linear
    activation: Callable[[torch.Tensor], torch.Tensor]
    output: _Linear

    def __call__(self, features: torch.Tensor, batch: int) -> torch.Tensor:
        normed = self.norm_attention(features)
        features = features + self.attention(normed, normed, batch)
        hidden = self.activation(self.hidden(self.norm_feed_forward(features)))
        return features + self.output(hidden)


@dataclass(frozen=True)
class _CrossBlock:
    """Stacked ``_CrossAttention``: body queries attend one hand's features, then feed-forward."""

    norm_query: _LayerNorm
    norm_context: _LayerNorm
    attention: _Attention
    norm_feed_forward: _LayerNorm
    hidden: _Linear
    activation: nn.Module
    output: _Linear

    def __call__(self, query: torch.Tensor, context: torch.Tensor, batch: int) -> torch.Tensor:
        context = self.norm_context(context)
        query = query + self.attention(self.norm_query(query), context, batch)
        hidden = self.activation(self.hidden(self.norm_feed_forward(query)))
        return query + self.output(hidden)


def _stack(tensors: list[torch.Tensor]) -> torch.Tensor:
    return torch.stack([tensor.detach() for tensor in tensors])


def _stacked_linear(weights: list[torch.Tensor], biases: list[torch.Tensor]) -> _Linear:
    """Return the ``_Linear`` of per-hand ``(out, in)`` weights: ``x @ W.T`` is ``x @ stacked``."""
    return _Linear(_stack(weights).transpose(1, 2), _stack(biases)[:, None])


def _linear(layers: list[nn.Linear]) -> _Linear:
    return _stacked_linear([layer.weight for layer in layers], [layer.bias for layer in layers])


def _in_projection(attentions: list[nn.MultiheadAttention], rows: slice) -> _Linear:
    return _stacked_linear(
        [attention.in_proj_weight[rows] for attention in attentions],
        [attention.in_proj_bias[rows] for attention in attentions],
    )


def _layer_norm(norms: list[nn.LayerNorm]) -> _LayerNorm:
    return _LayerNorm(
        _stack([norm.weight for norm in norms])[:, None],
        _stack([norm.bias for norm in norms])[:, None],
        norms[0].eps,
    )


def _attention(attentions: list[nn.MultiheadAttention]) -> _Attention:
    dim = attentions[0].embed_dim
    return _Attention(
        query=_in_projection(attentions, slice(0, dim)),
        key_value=_in_projection(attentions, slice(dim, 3 * dim)),
        output=_linear([attention.out_proj for attention in attentions]),
        heads=attentions[0].num_heads,
    )


def _encoder_layer(layers: list[nn.TransformerEncoderLayer]) -> _EncoderLayer:
    if not all(layer.norm_first for layer in layers):
        raise ValueError("the paired path implements norm-first encoder layers only.")
    return _EncoderLayer(
        norm_attention=_layer_norm([layer.norm1 for layer in layers]),
        attention=_attention([layer.self_attn for layer in layers]),
        norm_feed_forward=_layer_norm([layer.norm2 for layer in layers]),
        hidden=_linear([layer.linear1 for layer in layers]),
        activation=layers[0].activation,
        output=_linear([layer.linear2 for layer in layers]),
    )


def _cross_block(blocks: list[nn.Module]) -> _CrossBlock:
    return _CrossBlock(
        norm_query=_layer_norm([block.norm_query for block in blocks]),
        norm_context=_layer_norm([block.norm_context for block in blocks]),
        attention=_attention([block.attention for block in blocks]),
        norm_feed_forward=_layer_norm([block.norm_ff for block in blocks]),
        hidden=_linear([block.feed_forward[0] for block in blocks]),
        activation=blocks[0].feed_forward[1],
        output=_linear([block.feed_forward[3] for block in blocks]),
    )


@dataclass(frozen=True)
class _SlotReads:
    """Stacked ``SlotMemory`` reads: banks ``(hands, slots, width)``."""

    banks: torch.Tensor
    normalized_banks: torch.Tensor  # (hands, width, slots)
    temperatures: torch.Tensor  # (hands, 1, 1)

    def __call__(self, queries: torch.Tensor) -> torch.Tensor:
        """Return ``softmax(cos(q, m) / τ) @ m`` ``(hands, rows, width)`` of queries ``(…, rows,
        width)``, the same queries for both hands or one set per hand."""
        similarity = torch.matmul(F.normalize(queries, dim=-1), self.normalized_banks)
        return torch.bmm(torch.softmax(similarity / self.temperatures, dim=-1), self.banks)


def _slot_reads(memories: list[nn.Module]) -> _SlotReads:
    banks = _stack([memory.bank for memory in memories])
    temperatures = torch.tensor([memory.temperature for memory in memories])
    return _SlotReads(
        banks,
        F.normalize(banks, dim=-1).transpose(1, 2),
        temperatures.to(banks)[:, None, None],
    )


@dataclass(frozen=True)
class _SpatialMemory:
    """Both hands' SRM (eq. 2) on hand features ``(hands, batch, frames, dim)``."""

    reads: _SlotReads

    def __call__(self, hands: torch.Tensor, body: torch.Tensor) -> torch.Tensor:
        current = hands[:, :, :-1]
        queries = body[:, :-1].reshape(1, -1, body.shape[-1])
        residual = self.reads(queries).view(current.shape)
        following = current + spatial_dependency(current, residual)
        return torch.cat((hands[:, :, :1], following), dim=2)


@dataclass(frozen=True)
class _TemporalMemory:
    """Both hands' TMM on hand features ``(hands, batch, frames, dim)``: the two motion
    encoders as one convolution pair (the second grouped by hand)."""

    memory: TemporalMotionMemory
    hidden_weight: torch.Tensor  # (hands × dim, dim, 3)
    hidden_bias: torch.Tensor
    output_weight: torch.Tensor  # (hands, dim, 3)
    output_bias: torch.Tensor
    reads: _SlotReads

    def __call__(self, hands: torch.Tensor, body: torch.Tensor) -> torch.Tensor:
        self.memory.check_frames(body)
        hidden_layer, activation, output_layer = self.memory.motion_encoder
        hidden = F.conv1d(
            body.transpose(1, 2), self.hidden_weight, self.hidden_bias, padding=hidden_layer.padding
        )
        body_motion = F.conv1d(
            activation(hidden),
            self.output_weight,
            self.output_bias,
            padding=output_layer.padding,
            groups=len(hands),
        )  # F_B,M (batch, hands, frames)
        hand_motion = self.reads(body_motion.transpose(0, 1))  # F_SH,M (hands, batch, frames)
        return hands + hands * torch.softmax(hand_motion, dim=-1)[..., None]


def _temporal_memory(memories: list[TemporalMotionMemory]) -> _TemporalMemory:
    encoders = [memory.motion_encoder for memory in memories]
    return _TemporalMemory(
        memory=memories[0],
        hidden_weight=torch.cat([encoder[0].weight.detach() for encoder in encoders]),
        hidden_bias=torch.cat([encoder[0].bias.detach() for encoder in encoders]),
        output_weight=torch.cat([encoder[2].weight.detach() for encoder in encoders]),
        output_bias=torch.cat([encoder[2].bias.detach() for encoder in encoders]),
        reads=_slot_reads([memory.memory for memory in memories]),
    )


def _sources(network: nn.Module) -> list[torch.Tensor]:
    """Return the tensors of ``network`` that the stacked weights are copies of."""
    modules = [*network.disentangle, *network.hand_branches, *network.output_layers]
    modules += [*(network.srm or ()), *(network.tmm or ())]
    return [tensor for module in modules for tensor in (*module.parameters(), *module.buffers())]


class PairedHands:
    """Both hand sides of a ``BilateralHandNetwork``, weights stacked on a ``hands`` axis.

    Built from the network's tensors as they are; ``is_current`` says whether they still are.
    """

    def __init__(self, network: nn.Module) -> None:
        self._sources = _sources(network)
        self._versions = [tensor._version for tensor in self._sources]
        branches = [network.hand_branches[side % len(network.hand_branches)] for side in (0, 1)]
        self.disentangle_hidden = _linear([mlp[0] for mlp in network.disentangle])
        self.disentangle_activation = network.disentangle[0][1]
        self.disentangle_output = _linear([mlp[2] for mlp in network.disentangle])
        self.memories: list[_SpatialMemory | _TemporalMemory] = []
        if network.srm is not None:
            self.memories.append(_SpatialMemory(_slot_reads([srm.memory for srm in network.srm])))
        if network.tmm is not None:
            self.memories.append(_temporal_memory(list(network.tmm)))
        if network.config.tmm_before_srm:
            self.memories.reverse()
        self.positions = network.positions
        self.hand_layers = [
            _encoder_layer(list(layers))
            for layers in zip(*(branch.hand_transformer.layers for branch in branches), strict=True)
        ]
        self.cross = [
            _cross_block(list(blocks))
            for blocks in zip(*(branch.cross for branch in branches), strict=True)
        ]
        self.output_weight = torch.cat([layer.weight.detach() for layer in network.output_layers])
        self.output_bias = torch.cat([layer.bias.detach() for layer in network.output_layers])

    def is_current(self, network: nn.Module) -> bool:
        """Return whether ``network`` still holds the tensors these were stacked from, unchanged."""
        sources = _sources(network)
        return len(sources) == len(self._sources) and all(
            tensor is source and tensor._version == version
            for tensor, source, version in zip(sources, self._sources, self._versions, strict=True)
        )

    def branches(
        self, body_features: torch.Tensor, body_queries: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Return ``F_SH`` ``(batch, frames, 2, dim)`` and the two branches' body queries side
        by side ``(batch, frames, 2 × dim)`` (left then right), of the body features ``F_B``
        and the body transformer's queries ``(batch, frames, dim)``."""
        batch, frames, dim = body_features.shape
        rows = body_features.reshape(1, -1, dim).expand(2, -1, -1)
        hidden = self.disentangle_activation(self.disentangle_hidden(rows))
        single = self.disentangle_output(hidden)  # F_SH (hands, rows, dim)
        hands = single.view(2, batch, frames, dim)
        for memory in self.memories:
            hands = memory(hands, body_features)
        keys_values = self.positions(hands.reshape(2 * batch, frames, dim)).view(2, -1, dim)
        for layer in self.hand_layers:
            keys_values = layer(keys_values, batch)
        queries = body_queries.reshape(1, -1, dim).expand(2, -1, -1)
        for block in self.cross:
            queries = block(queries, keys_values, batch)
        single = single.transpose(0, 1).view(batch, frames, 2, dim)
        return single, queries.transpose(0, 1).reshape(batch, frames, 2 * dim)

    def output(self, decoded: torch.Tensor) -> torch.Tensor:
        """Return both output layers' hands ``(batch, frames, 90)`` of ``decoded`` features."""
        return F.linear(decoded, self.output_weight, self.output_bias)
