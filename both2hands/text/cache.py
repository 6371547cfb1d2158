"""A text encoder wrapper that encodes each distinct text once, and its file format.

Training sees the same few thousand sentences every epoch; ``CachedTextEncoder`` encodes each of
them once (``prefill`` before the first epoch, with a progress bar) and answers later calls from
memory. The cache saves to one ``.safetensors`` file: the ``(texts, dim)`` tensor ``embeddings`` and,
in the header metadata, the texts and the encoder spec as JSON. Loading it for an encoder whose spec
differs raises ``TextEncoderMismatchError``. ``encode_tokens`` results are remembered too (per text
and length), in memory only.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save_file
from tqdm.auto import tqdm

from both2hands.text.base import TextEncoder, validate_texts
from both2hands.text.errors import TextEncoderMismatchError, TextTooLongError
from both2hands.text.registry import same_text_encoder

__all__ = ["CachedTextEncoder"]

_FORMAT = "both2hands.text_embedding_cache"
_VERSION = "1"


class CachedTextEncoder:
    """A ``TextEncoder`` that remembers the embedding of every text it has encoded.

    It has the wrapped encoder's ``name``, ``dim``, ``max_tokens`` and ``spec()``, so a model
    trained through it records the wrapped encoder. Rows are kept on the CPU.
    """

    def __init__(self, encoder: TextEncoder) -> None:
        self.encoder = encoder
        self._embeddings: dict[str, torch.Tensor] = {}
        self._tokens: dict[tuple[str, int], torch.Tensor] = {}

    @property
    def name(self) -> str:
        """Return the wrapped encoder's registry name."""
        return self.encoder.name

    @property
    def dim(self) -> int:
        """Return the wrapped encoder's embedding size."""
        return self.encoder.dim

    @property
    def max_tokens(self) -> int:
        """Return the wrapped encoder's context length in tokens."""
        return self.encoder.max_tokens

    @property
    def texts(self) -> list[str]:
        """Return the cached texts in the order they were first encoded."""
        return list(self._embeddings)

    def __len__(self) -> int:
        return len(self._embeddings)

    def __contains__(self, text: object) -> bool:
        return text in self._embeddings

    def __repr__(self) -> str:
        return f"CachedTextEncoder({self.encoder!r}, texts={len(self)})"

    def spec(self) -> dict[str, Any]:
        """Return the wrapped encoder's spec."""
        return self.encoder.spec()

    def encode(self, texts: Sequence[str]) -> torch.Tensor:
        """Return the ``(batch, dim)`` float32 CPU embeddings of ``texts``, encoding only new ones.

        Raises:
            as the wrapped encoder's ``encode``, with indices into ``texts``.
        """
        texts = validate_texts(texts)
        new_texts = list(dict.fromkeys(text for text in texts if text not in self._embeddings))
        if new_texts:
            self._add(new_texts, texts)
        return torch.stack([self._embeddings[text] for text in texts])

    def encode_tokens(self, texts: Sequence[str], length: int) -> torch.Tensor:
        """Return the wrapped encoder's ``encode_tokens`` output, encoding only new texts."""
        texts = validate_texts(texts)
        new_texts = list(dict.fromkeys(t for t in texts if (t, length) not in self._tokens))
        if new_texts:
            try:
                features = self.encoder.encode_tokens(new_texts, length)
            except TextTooLongError as error:
                index = texts.index(new_texts[error.index])
                raise TextTooLongError(index, error.tokens, error.limit) from None
            for text, rows in zip(new_texts, features, strict=True):
                self._tokens[text, length] = rows
                self._embeddings.setdefault(text, rows[0])
        return torch.stack([self._tokens[text, length] for text in texts])

    def prefill(
        self, texts: Iterable[str], *, batch_size: int = 256, show_progress: bool = True
    ) -> int:
        """Return how many new distinct texts were encoded, ``batch_size`` per call to the encoder.

        Texts already cached are skipped; ``show_progress`` shows a tqdm bar over the new ones.
        """
        texts = validate_texts(list(texts))
        new_texts = list(dict.fromkeys(text for text in texts if text not in self._embeddings))
        with tqdm(
            total=len(new_texts), desc="encoding texts", unit="text", disable=not show_progress
        ) as progress:
            for start in range(0, len(new_texts), batch_size):
                chunk = new_texts[start : start + batch_size]
                self._add(chunk, texts)
                progress.update(len(chunk))
        return len(new_texts)

    def save(self, path: str | Path) -> None:
        """Write the cached texts, their embeddings and the encoder spec to one ``.safetensors`` file.

        The file is replaced atomically: an interrupted save leaves the old file as it was.
        """
        path = Path(path)
        embeddings = (
            torch.stack(list(self._embeddings.values()))
            if self._embeddings
            else torch.empty(0, self.dim)
        )
        metadata = {
            "format": _FORMAT,
            "version": _VERSION,
            "encoder": json.dumps(self.spec()),
            "texts": json.dumps(self.texts, ensure_ascii=False),
        }
        if not path.parent.is_dir():
            raise FileNotFoundError(f"{path}: the output folder {path.parent} does not exist.")
        temporary = path.with_name(f".{path.name}.tmp")
        try:
            save_file({"embeddings": embeddings.contiguous()}, str(temporary), metadata=metadata)
            temporary.replace(path)
        finally:
            temporary.unlink(missing_ok=True)

    @classmethod
    def load(cls, path: str | Path, encoder: TextEncoder) -> CachedTextEncoder:
        """Return a cache for ``encoder`` filled from a file written by ``save``.

        Raises:
            FileNotFoundError: no such file.
            ValueError: a file that is not a text-embedding cache, or is inconsistent.
            TextEncoderMismatchError: the file was made with another encoder than ``encoder``.
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such text-embedding cache file.")
        texts, spec, embeddings = _read(path)
        if not same_text_encoder(spec, encoder.spec()):
            raise TextEncoderMismatchError(
                f"{path} holds embeddings of text encoder {spec}, but the encoder in use is "
                f"{encoder.spec()}; delete the cache or use the encoder it was made with."
            )
        if embeddings.shape != (len(texts), encoder.dim):
            raise ValueError(
                f"{path}: 'embeddings' has shape {tuple(embeddings.shape)}, expected "
                f"({len(texts)}, {encoder.dim}) for {len(texts)} texts."
            )
        cache = cls(encoder)
        cache._embeddings = dict(zip(texts, embeddings, strict=True))
        return cache

    def _add(self, new_texts: list[str], texts: list[str]) -> None:
        """Encode distinct, not yet cached ``new_texts`` (taken from the caller's ``texts``)."""
        try:
            embeddings = self.encoder.encode(new_texts)
        except TextTooLongError as error:
            # Report the position in the caller's list, not in the list of new texts.
            index = texts.index(new_texts[error.index])
            raise TextTooLongError(index, error.tokens, error.limit) from None
        self._embeddings.update(zip(new_texts, embeddings, strict=True))


def _read(path: Path) -> tuple[list[str], dict[str, Any], torch.Tensor]:
    """Return the texts, encoder spec and ``(texts, dim)`` embeddings stored in a cache file."""
    try:
        with safe_open(str(path), framework="pt") as file:
            metadata = file.metadata() or {}
            if metadata.get("format") != _FORMAT:
                raise ValueError(
                    f"{path} is not a both2hands text-embedding cache (no '{_FORMAT}' header)."
                )
            if metadata.get("version") != _VERSION:
                raise ValueError(
                    f"{path}: text-embedding cache version {metadata.get('version')!r}, expected {_VERSION}."
                )
            embeddings = file.get_tensor("embeddings")
        texts = json.loads(metadata["texts"])
        spec = json.loads(metadata["encoder"])
    except (SafetensorError, KeyError, json.JSONDecodeError) as error:
        raise ValueError(f"{path}: not a readable text-embedding cache ({error}).") from error
    return texts, spec, embeddings.float()
