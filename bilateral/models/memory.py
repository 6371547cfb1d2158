"""Slot memories: the Spatial-Residual Memory (SRM) and the Temporal-Motion Memory (TMM).

Both read a bank of slots with a query by cosine similarity and a softmax over the slots (so
gradients reach the query), and during training move the arg-max slot of each query towards a
value, ``m_r = γ m_r + (1 − γ) f`` (paper §3.2, γ = 0.8). The bank is a buffer: it is learnt by
the momentum update only, and saved with the weights.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["SlotMemory", "SpatialResidualMemory", "TemporalMotionMemory", "spatial_dependency"]

_OUTER_PRODUCT_ELEMENTS = 1 << 18
"""Outer-product elements SRM builds at once (1 MiB of float32: 16 frames at C = 128)."""


class SlotMemory(nn.Module):
    """A bank of ``slots`` vectors ``(slots, dim)`` with a soft read and a momentum write.

    Attributes:
        bank: ``(slots, dim)`` the slots, randomly initialised (paper: "randomized").
        momentum: ``γ`` of the update.
        temperature: cosine similarities are divided by it before the softmax.
    """

    def __init__(self, slots: int, dim: int, momentum: float = 0.8, temperature: float = 0.1):
        super().__init__()
        self.register_buffer("bank", torch.randn(slots, dim))
        self.momentum = momentum
        self.temperature = temperature

    def similarity(self, query: torch.Tensor) -> torch.Tensor:
        """Return cosine similarities ``(..., slots)`` of queries ``(..., dim)`` to every slot."""
        return F.normalize(query, dim=-1) @ F.normalize(self.bank, dim=-1).T

    def read(self, query: torch.Tensor) -> torch.Tensor:
        """Return ``softmax(cos(query, m) / τ) @ m`` ``(..., dim)``: the differentiable read."""
        affinity = torch.softmax(self.similarity(query) / self.temperature, dim=-1)
        return affinity @ self.bank

    def nearest(self, query: torch.Tensor) -> torch.Tensor:
        """Return the arg-max slot ``(..., dim)`` of each query (the hard read)."""
        return self.bank[self.similarity(query).argmax(-1)]

    @torch.no_grad()
    def update(self, query: torch.Tensor, value: torch.Tensor) -> None:
        """Move each query's arg-max slot towards its value: ``m_r = γ m_r + (1 − γ) f``.

        Queries of one batch that pick the same slot contribute the mean of their values, so the
        update does not depend on the order of the batch.
        """
        chosen = self.similarity(query.detach()).argmax(-1).reshape(-1)
        values = value.detach().reshape(-1, self.bank.shape[1]).to(self.bank.dtype)
        sums = torch.zeros_like(self.bank).index_add_(0, chosen, values)
        counts = torch.bincount(chosen, minlength=self.bank.shape[0]).to(self.bank.dtype)
        hit = counts > 0
        means = sums[hit] / counts[hit, None]
        bank = self.bank.clone()  # a new tensor: reads of this step keep the bank they used
        bank[hit] = self.momentum * bank[hit] + (1 - self.momentum) * means
        self.bank = bank


class SpatialResidualMemory(nn.Module):
    """SRM: ``F_SH^{t+1} = F_SH^t + F_SH^t ⊗ softmax(F_Δ^t′ ⊗ F_SH^t)`` (eq. 2).

    ``F_Δ^t`` is the memory read with the body feature ``F_B^t`` as query. ``F_Δ′ ⊗ F`` is the
    ``(dim, dim)`` outer product of the two row vectors, the softmax runs over its rows, and the
    frame-``t`` result becomes the feature of frame ``t + 1`` (frame 0 keeps its own feature).
    """

    def __init__(self, dim: int, slots: int, momentum: float, temperature: float) -> None:
        super().__init__()
        self.memory = SlotMemory(slots, dim, momentum, temperature)

    def forward(self, hand: torch.Tensor, body: torch.Tensor) -> torch.Tensor:
        """Return spatially enhanced hand features ``(batch, frames, dim)``.

        Args:
            hand: single-hand features ``F_SH`` ``(batch, frames, dim)``.
            body: body features ``F_B`` ``(batch, frames, dim)``, the memory queries.
        """
        # Frame t's result becomes frame t + 1's feature: the last frame's would be dropped.
        current = hand[:, :-1]
        following = current + spatial_dependency(current, self.memory.read(body[:, :-1]))
        if self.training:
            self.memory.update(body, hand)
        return torch.cat((hand[:, :1], following), dim=1)


def spatial_dependency(hand: torch.Tensor, residual: torch.Tensor) -> torch.Tensor:
    """Return ``F_SH ⊗ softmax(F_Δ′ ⊗ F_SH)`` ``(..., dim)`` of features and reads ``(..., dim)``.

    Every frame's ``(dim, dim)`` outer product and softmax are 64 KiB each at C = 128, a whole
    window's 4 MiB each. Built for the whole batch at once, those buffers came as fresh pages
    from the system on every call (about 4,000 page faults per paper-size window, both hands)
    and cost more than the exponentials. They are built a few frames at a time instead, and
    without autograd every chunk reuses one block, which the allocator then hands back call
    after call (a few faults per window). Each frame's values are the same either way.
    """
    dim = hand.shape[-1]
    frames = max(1, _OUTER_PRODUCT_ELEMENTS // (dim * dim))
    hand_rows, residual_rows = hand.reshape(-1, dim), residual.reshape(-1, dim)
    if torch.is_grad_enabled():  # out= buffers have no gradient: a fresh pair per chunk
        pieces = zip(hand_rows.split(frames), residual_rows.split(frames), strict=True)
        return torch.cat([_frames_dependency(*piece) for piece in pieces]).reshape(hand.shape)
    rows = hand_rows.shape[0]
    workspace = hand.new_empty(2, min(frames, rows), dim, dim)
    result = torch.empty_like(hand_rows)
    for start in range(0, rows, frames):
        features = hand_rows[start : start + frames]
        reads = residual_rows[start : start + frames]
        outer, dependency = workspace[:, : features.shape[0]]
        torch.mul(reads[:, :, None], features[:, None, :], out=outer)
        torch.softmax(outer, dim=-1, out=dependency)
        torch.bmm(features[:, None, :], dependency, out=result[start : start + frames, None])
    return result.reshape(hand.shape)


def _frames_dependency(hand: torch.Tensor, residual: torch.Tensor) -> torch.Tensor:
    """Return ``spatial_dependency`` of frames ``(frames, dim)`` (differentiable)."""
    dependency = torch.softmax(residual[:, :, None] * hand[:, None, :], dim=-1)
    return torch.bmm(hand[:, None, :], dependency)[:, 0]


class TemporalMotionMemory(nn.Module):
    """TMM: ``F_SH = F_SH + F_SH ⊙ softmax(F_SH,M)`` with ``F_SH,M`` read from a temporal bank.

    A motion encoder (two temporal convolutions) turns the body features into the body motion
    embedding ``F_B,M ∈ R^{T×1}``, one value per frame; it queries a bank whose slots are whole
    ``T``-frame hand motion embeddings. The softmax runs over the frames.
    """

    def __init__(
        self, dim: int, frames: int, slots: int, momentum: float, temperature: float
    ) -> None:
        super().__init__()
        self.frames = frames
        self.motion_encoder = nn.Sequential(
            nn.Conv1d(dim, dim, kernel_size=3, padding=1),
            nn.GELU(),
            nn.Conv1d(dim, 1, kernel_size=3, padding=1),
        )
        self.memory = SlotMemory(slots, frames, momentum, temperature)

    def forward(self, hand: torch.Tensor, body: torch.Tensor) -> torch.Tensor:
        """Return temporally enhanced hand features ``(batch, frames, dim)``.

        Args:
            hand: single-hand features ``(batch, frames, dim)``.
            body: body features ``(batch, frames, dim)``; ``frames`` must be the bank's length.
        """
        self.check_frames(body)
        body_motion = self.motion_encoder(body.transpose(1, 2))[:, 0]  # F_B,M (batch, frames)
        hand_motion = self.memory.read(body_motion)  # F_SH,M
        if self.training:
            self.memory.update(body_motion, body_motion)
        return hand + hand * torch.softmax(hand_motion, dim=-1)[..., None]

    def check_frames(self, body: torch.Tensor) -> None:
        """Raise ``ValueError`` unless ``body`` ``(batch, frames, dim)`` has the bank's length."""
        if body.shape[1] != self.frames:
            raise ValueError(
                f"TMM works on {self.frames}-frame windows, got {body.shape[1]} frames."
            )
