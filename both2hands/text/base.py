"""The text-encoder interface, input validation and the batching base class of the encoders.

Every encoder maps a list of ``batch`` strings to a ``(batch, dim)`` float32 CPU tensor of
L2-normalised sentence embeddings, deterministically and without gradients. ``encode_tokens``
also returns the per-token features the sentence embedding was pooled from, for models that
attend to the words of a text (``DenoiserConfig.text_tokens``).
"""

from __future__ import annotations

import warnings
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any, ClassVar, Protocol, runtime_checkable

import torch
import torch.nn.functional as F

from both2hands.text.errors import TextTooLongError

__all__ = [
    "DEFAULT_BATCH_SIZE",
    "BatchedTextEncoder",
    "TextEncoder",
    "token_padding_mask",
    "validate_texts",
]

DEFAULT_BATCH_SIZE = 64


@runtime_checkable
class TextEncoder(Protocol):
    """What the models, the pipeline and the trainer need from a text encoder."""

    @property
    def name(self) -> str:
        """Return the registry name (``build_text_encoder`` key), e.g. ``"minilm"``."""
        ...

    @property
    def dim(self) -> int:
        """Return the embedding size ``dim``."""
        ...

    @property
    def max_tokens(self) -> int:
        """Return the context length in tokens, start and end tokens included."""
        ...

    def encode(self, texts: Sequence[str]) -> torch.Tensor:
        """Return the ``(batch, dim)`` float32 CPU embeddings of ``texts``, each of unit L2 norm."""
        ...

    def encode_tokens(self, texts: Sequence[str], length: int) -> torch.Tensor:
        """Return ``(batch, 1 + length, dim)``: the ``encode`` row, then per-token features.

        Row 0 is the unit sentence embedding of ``encode``; rows ``1 .. n`` are the features of the
        text's first ``n <= length`` tokens (start and end tokens included) that it was pooled
        from; the remaining rows are exactly zero (``token_padding_mask`` finds them).
        """
        ...

    def spec(self) -> dict[str, Any]:
        """Return the JSON-serialisable description that ``build_text_encoder`` rebuilds from."""
        ...


def token_padding_mask(text: torch.Tensor) -> torch.Tensor:
    """Return ``(batch, length)`` True at the padding rows of ``encode_tokens`` output's tokens.

    ``text`` is ``(batch, 1 + length, dim)``; row 0 (the sentence embedding) is not part of the
    mask. A token row is padding when it is exactly zero, which a real feature never is.
    """
    return (text[:, 1:] == 0).all(dim=-1)


def validate_texts(texts: Sequence[str]) -> list[str]:
    """Return ``texts`` as a list after checking it holds at least one non-blank string.

    Raises:
        TypeError: for a single ``str`` (not a list of them) or an item that is not a ``str``.
        ValueError: for an empty list, or an empty / whitespace-only text (naming its index).
    """
    if isinstance(texts, str):
        raise TypeError(
            f"texts must be a sequence of strings, got the single str {texts!r}; pass [text]."
        )
    texts = list(texts)
    if not texts:
        raise ValueError("texts is empty; expected at least one text.")
    for index, text in enumerate(texts):
        if not isinstance(text, str):
            raise TypeError(f"text {index} is a {type(text).__name__}, expected a str.")
        if not text.strip():
            raise ValueError(f"text {index} is empty or whitespace only ({text!r}).")
    return texts


class BatchedTextEncoder(ABC):
    """Base of the shipped encoders: validation, the too-long policy, length-sorted batching.

    A subclass sets ``name``, ``dim`` and ``max_tokens``, and implements ``_token_ids`` (the full
    token ids of each text, start and end tokens included) and ``_forward`` (the pooled and the
    per-token features of a batch of token-id lists, each at most ``max_tokens`` long).

    Too-long policy: a text with more than ``max_tokens`` tokens raises ``TextTooLongError`` unless
    the encoder was built with ``truncate=True``; then its tokens are cut to ``max_tokens`` (the end
    token kept) and one ``UserWarning`` per ``encode`` call says how many texts were cut.
    """

    name: ClassVar[str]
    dim: int
    max_tokens: int

    def __init__(self, *, truncate: bool = False, batch_size: int = DEFAULT_BATCH_SIZE) -> None:
        if batch_size < 1:
            raise ValueError(f"batch_size must be at least 1, got {batch_size}.")
        self.truncate = truncate
        self.batch_size = batch_size

    def __repr__(self) -> str:
        return f"{type(self).__name__}(spec={self.spec()})"

    @abstractmethod
    def spec(self) -> dict[str, Any]:
        """Return the JSON-serialisable description that ``build_text_encoder`` rebuilds from."""

    @abstractmethod
    def _token_ids(self, texts: list[str]) -> list[list[int]]:
        """Return each text's token ids, start and end tokens included, not truncated."""

    @abstractmethod
    def _forward(self, token_ids: list[list[int]]) -> tuple[torch.Tensor, torch.Tensor]:
        """Return the pooled ``(batch, dim)`` (not yet normalised) and the per-token features
        ``(batch, tokens, dim)`` of a token batch; a text's rows past its length are ignored."""

    def encode(self, texts: Sequence[str]) -> torch.Tensor:
        """Return the ``(batch, dim)`` float32 CPU embeddings of ``texts``, each of unit L2 norm.

        Texts are sorted by token count and encoded ``batch_size`` at a time (so a batch pads to
        similar lengths); the rows come back in the input order. The result is an ordinary tensor
        (not an inference tensor), so it can feed a model that is being trained.

        Raises:
            TypeError, ValueError: see ``validate_texts``.
            TextTooLongError: for a text over ``max_tokens`` tokens unless ``truncate=True``.
        """
        return self._encode(texts, 0)

    def encode_tokens(self, texts: Sequence[str], length: int) -> torch.Tensor:
        """Return ``(batch, 1 + length, dim)``: the ``encode`` row, then per-token features.

        Row 0 is the unit sentence embedding of ``encode`` (which sees every token); rows
        ``1 .. n`` hold the features of the text's first ``n <= length`` tokens, start and end
        tokens included, as the encoder's last layer gives them (not normalised); the rows after
        them are exactly zero (``token_padding_mask``).

        Raises:
            as ``encode``; ValueError for ``length < 1``.
        """
        if length < 1:
            raise ValueError(f"length must be at least 1 token, got {length}.")
        return self._encode(texts, length)

    def _encode(self, texts: Sequence[str], length: int) -> torch.Tensor:
        """Return ``encode`` (``length == 0``) or ``encode_tokens`` output."""
        texts = validate_texts(texts)
        token_ids = self._fit_to_context(self._token_ids(texts))
        order = sorted(range(len(texts)), key=lambda index: len(token_ids[index]))
        # Filled outside inference mode so that the caller gets an ordinary tensor.
        output = torch.zeros(len(texts), 1 + length, self.dim)
        for start in range(0, len(order), self.batch_size):
            rows = order[start : start + self.batch_size]
            batch = [token_ids[index] for index in rows]
            with torch.inference_mode():
                pooled, tokens = self._forward(batch)
                pooled = F.normalize(pooled.float(), dim=-1).cpu()
                tokens = tokens[:, :length].float().cpu()
            output[rows, 0] = pooled
            for row, ids, features in zip(rows, batch, tokens, strict=True):
                count = min(len(ids), length)
                output[row, 1 : 1 + count] = features[:count]
        return output[:, 0] if length == 0 else output

    def _fit_to_context(self, token_ids: list[list[int]]) -> list[list[int]]:
        """Return ``token_ids`` with over-long entries cut (end token kept) or raise, per policy."""
        too_long = [index for index, ids in enumerate(token_ids) if len(ids) > self.max_tokens]
        if not too_long:
            return token_ids
        first = too_long[0]
        if not self.truncate:
            raise TextTooLongError(first, len(token_ids[first]), self.max_tokens)
        warnings.warn(
            f"{len(too_long)} text(s) longer than the text encoder's {self.max_tokens} tokens were "
            f"truncated (the first: text {first}, {len(token_ids[first])} tokens).",
            UserWarning,
            stacklevel=3,
        )
        limit = self.max_tokens
        return [ids if len(ids) <= limit else [*ids[: limit - 1], ids[-1]] for ids in token_ids]
