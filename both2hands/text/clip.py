"""The paper's frozen CLIP ViT-L/14 text encoder, loaded from a local open_clip checkpoint.

Only the text tower is built and only its weights are read (the ``visual.*`` tensors of a
safetensors file are never loaded; a torch file is memory-mapped so they never enter memory). The
output is CLIP's ``encode_text``: the end-of-text token's features after the final LayerNorm and the
text projection, L2-normalised (CLIP's convention), ``(batch, 768)`` for ViT-L/14.

``open_clip`` is imported on first use: importing it takes about 4 s.
"""

from __future__ import annotations

import functools
import hashlib
import json
import zipfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch
from torch import nn

from both2hands.text.base import DEFAULT_BATCH_SIZE, BatchedTextEncoder
from both2hands.text.errors import (
    MissingTextEncoderWeightsError,
    TextEncoderMismatchError,
    TextEncoderWeightsError,
)

if TYPE_CHECKING:
    from open_clip.tokenizer import SimpleTokenizer
    from open_clip.transformer import TextTransformer

__all__ = ["DEFAULT_CLIP_CONFIG", "ClipTextEncoder", "OpenClipTextEncoder", "build_text_tower"]

DEFAULT_CLIP_CONFIG = "ViT-L-14-quickgelu"
"""open_clip's config for the OpenAI ViT-L/14 weights (which were trained with QuickGELU)."""

_WEIGHTS_HELP = (
    "The CLIP ViT-L/14 text encoder needs the OpenAI ViT-L/14 weights as a local file; nothing is "
    "downloaded. Fetch them once on a machine with internet, e.g. open_clip's own file "
    "'open_clip_model.safetensors' from the Hugging Face repository "
    "timm/vit_large_patch14_clip_224.openai, and pass its path: "
    "ClipTextEncoder(checkpoint=PATH), build_text_encoder('clip-vit-l-14', checkpoint=PATH) or "
    "--text-encoder-checkpoint PATH on the command line. See docs/text-encoders.md."
)

# Tensors of a CLIP checkpoint that are not part of the text tower (OpenAI's TorchScript state dict
# also stores three config integers as tensors).
_NON_TOWER_KEYS = frozenset(
    ("logit_scale", "logit_bias", "input_resolution", "context_length", "vocab_size")
)


def build_text_tower(model_config: Mapping[str, Any]) -> TextTransformer:
    """Return open_clip's text tower (randomly initialised) for an open_clip model config.

    ``model_config`` is a config such as ``open_clip.get_model_config("ViT-L-14-quickgelu")``:
    ``embed_dim``, ``text_cfg`` and optionally ``quick_gelu``; ``vision_cfg`` is ignored.
    """
    from open_clip.model import _build_text_tower

    text_config = dict(model_config["text_cfg"])
    if text_config.get("hf_model_name"):
        raise ValueError(
            f"text config uses the Hugging Face model {text_config['hf_model_name']!r}, which open_clip "
            "would download; only open_clip's own text transformer is supported."
        )
    # The private builder is open_clip's single place that maps a text config to modules
    # (activation, norm, pooling), so the tower matches what open_clip.create_model would build.
    return _build_text_tower(
        model_config["embed_dim"],
        text_config,
        quick_gelu=bool(model_config.get("quick_gelu", False)),
    )


class OpenClipTextEncoder(BatchedTextEncoder):
    """Base of the open_clip encoders: CLIP's BPE tokenizer in front of a text tower.

    Each batch runs at its longest text rather than padded to the full context: with the causal
    attention mask the end-of-text features do not depend on the padding after them, so this gives
    the same result up to float rounding (about 1e-6) and is several times faster on a CPU.
    """

    def __init__(
        self,
        tower: TextTransformer,
        *,
        truncate: bool = False,
        batch_size: int = DEFAULT_BATCH_SIZE,
        device: str | torch.device = "cpu",
    ) -> None:
        super().__init__(truncate=truncate, batch_size=batch_size)
        self._device = torch.device(device)
        self._tower = tower.eval().requires_grad_(False).to(self._device)
        self._tower.output_tokens = True  # forward returns (pooled, per-token features)
        self._tokenizer = _bpe_tokenizer()
        self.dim = int(tower.output_dim)
        self.max_tokens = int(tower.context_length)
        # Trimming the padding is exact only under a causal mask, without an appended class token
        # and when pooling does not read the last position.
        trimmable = tower.cls_emb is None and tower.pool_type != "last"
        self._causal_mask = tower.attn_mask if trimmable else None

    def _token_ids(self, texts: list[str]) -> list[list[int]]:
        start, end = self._tokenizer.sot_token_id, self._tokenizer.eot_token_id
        return [[start, *self._tokenizer.encode(text), end] for text in texts]

    def _forward(self, token_ids: list[list[int]]) -> tuple[torch.Tensor, torch.Tensor]:
        if self._causal_mask is None:
            pooled, tokens = self._tower(self._padded(token_ids, self.max_tokens))
        else:
            length = max(map(len, token_ids))
            self._tower.attn_mask = self._causal_mask[:length, :length]
            try:
                pooled, tokens = self._tower(self._padded(token_ids, length))
            finally:
                self._tower.attn_mask = self._causal_mask
        # The tower's per-token outputs are ``width`` wide; its projection maps them to ``dim``
        # as it maps the pooled token.
        projection = self._tower.text_projection
        if isinstance(projection, nn.Linear):
            tokens = projection(tokens)
        elif projection is not None:
            tokens = tokens @ projection
        return pooled, tokens

    def _padded(self, token_ids: list[list[int]], length: int) -> torch.Tensor:
        """Return the ``(batch, length)`` token ids on the tower's device, zero-padded (CLIP's pad)."""
        tokens = torch.zeros(len(token_ids), length, dtype=torch.long)
        for row, ids in enumerate(token_ids):
            tokens[row, : len(ids)] = torch.tensor(ids)
        return tokens.to(self._device)


class ClipTextEncoder(OpenClipTextEncoder):
    """The frozen CLIP text tower of the paper (ViT-L/14, OpenAI weights), from a local file.

    Args:
        checkpoint: an open_clip or OpenAI CLIP state dict as ``.safetensors`` (preferred) or a torch
            file (``.bin``/``.pt``/``.pth``, read with ``weights_only=True``); keys as open_clip's
            ``CLIP`` (``token_embedding.weight``, ``transformer.*``, ``visual.*``, ...) or
            ``CustomTextCLIP`` (``text.*``), optionally under ``state_dict`` / ``module.``.
        model_config: an open_clip model config name (default ``"ViT-L-14-quickgelu"``; use
            ``"ViT-L-14"`` for weights trained with GELU, such as LAION's) or a config dict.
        weights_sha256: if given, the digest ``spec()`` recorded; other weights raise
            ``TextEncoderMismatchError``.
        truncate, batch_size: see ``BatchedTextEncoder``.
        device: where the tower runs; outputs are always on the CPU.

    Raises:
        MissingTextEncoderWeightsError: no checkpoint given, or the file does not exist.
        TextEncoderWeightsError: an unreadable file, a TorchScript archive, or tensors whose names
            or shapes are not the configured text tower's.
    """

    name = "clip-vit-l-14"

    def __init__(
        self,
        checkpoint: str | Path | None = None,
        *,
        model_config: str | Mapping[str, Any] = DEFAULT_CLIP_CONFIG,
        weights_sha256: str | None = None,
        truncate: bool = False,
        batch_size: int = DEFAULT_BATCH_SIZE,
        device: str | torch.device = "cpu",
    ) -> None:
        if checkpoint is None:
            raise MissingTextEncoderWeightsError(
                f"No text-encoder checkpoint was given. {_WEIGHTS_HELP}"
            )
        path = Path(checkpoint).expanduser().resolve()
        if not path.is_file():
            raise MissingTextEncoderWeightsError(f"{path}: no such file. {_WEIGHTS_HELP}")
        config = _resolve_config(model_config)
        tower = build_text_tower(config)
        label = repr(model_config) if isinstance(model_config, str) else "(the given dict)"
        _load_tower_weights(tower, path, label)
        self._checkpoint = path
        self._model_config = (
            model_config if isinstance(model_config, str) else json.loads(json.dumps(config))
        )
        self._weights_sha256 = _state_digest(tower.state_dict().items())
        if weights_sha256 is not None and weights_sha256 != self._weights_sha256:
            raise TextEncoderMismatchError(
                f"{path} holds other text-encoder weights (sha256 {self._weights_sha256[:12]}...) than "
                f"the ones recorded (sha256 {weights_sha256[:12]}...); pass the checkpoint it was made with."
            )
        super().__init__(tower, truncate=truncate, batch_size=batch_size, device=device)

    def spec(self) -> dict[str, Any]:
        """Return the name, checkpoint path, model config and weights digest of this encoder."""
        return {
            "name": self.name,
            "checkpoint": str(self._checkpoint),
            "model_config": self._model_config,
            "weights_sha256": self._weights_sha256,
        }


@functools.cache
def _bpe_tokenizer() -> SimpleTokenizer:
    """Return CLIP's BPE tokenizer (its vocabulary ships inside open_clip), built once per process."""
    from open_clip.tokenizer import SimpleTokenizer

    return SimpleTokenizer()


def _resolve_config(model_config: str | Mapping[str, Any]) -> dict[str, Any]:
    """Return the open_clip model config dict named by (or given as) ``model_config``."""
    if not isinstance(model_config, str):
        missing = [key for key in ("embed_dim", "text_cfg") if key not in model_config]
        if missing:
            raise ValueError(
                f"model_config lacks the key(s) {missing}; expected an open_clip model config."
            )
        return dict(model_config)
    from open_clip import get_model_config

    config = get_model_config(model_config)
    if config is None:
        raise ValueError(
            f"model_config {model_config!r} is not an open_clip model config; see open_clip.list_models() "
            f"(the paper's OpenAI weights use {DEFAULT_CLIP_CONFIG!r})."
        )
    return config


def _load_tower_weights(tower: TextTransformer, path: Path, config_label: str) -> None:
    """Copy the text-tower tensors of the checkpoint at ``path`` into ``tower``, checking them."""
    state = _read_text_state(path)
    expected = tower.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    if missing or unexpected:
        raise TextEncoderWeightsError(
            f"{path} does not hold the text tower of open_clip config {config_label}: missing keys "
            f"{_preview(missing)}, unexpected keys {_preview(unexpected)}. Expected an open_clip/OpenAI "
            "CLIP state dict (a timm-format 'model.safetensors' is not one)."
        )
    for key in sorted(state):
        if state[key].shape != expected[key].shape:
            raise TextEncoderWeightsError(
                f"{path}: tensor '{key}' has shape {tuple(state[key].shape)}, open_clip config "
                f"{config_label} expects {tuple(expected[key].shape)}; is model_config right "
                f"({DEFAULT_CLIP_CONFIG!r} for the OpenAI ViT-L/14 weights)?"
            )
    tower.load_state_dict(state)


def _read_text_state(path: Path) -> dict[str, torch.Tensor]:
    """Return the text-tower tensors of a CLIP checkpoint, keyed as in open_clip's ``TextTransformer``."""
    if path.suffix == ".safetensors":
        from safetensors import SafetensorError, safe_open

        try:
            with safe_open(str(path), framework="pt") as file:
                return {
                    tower_key: file.get_tensor(key)
                    for key in file.keys()  # noqa: SIM118 (a safe_open handle is not a Mapping)
                    if (tower_key := _tower_key(key)) is not None
                }
        except SafetensorError as error:
            raise TextEncoderWeightsError(
                f"{path}: not a readable safetensors file ({error})."
            ) from error
    return {
        tower_key: tensor
        for key, tensor in _read_torch_state(path).items()
        if (tower_key := _tower_key(key)) is not None
    }


def _read_torch_state(path: Path) -> dict[str, torch.Tensor]:
    """Return the state dict stored in a torch file, read with ``weights_only=True``."""
    is_zip = zipfile.is_zipfile(path)
    if is_zip and _is_torchscript(path):
        raise TextEncoderWeightsError(
            f"{path} is a TorchScript archive (such as OpenAI's original ViT-L-14.pt), which cannot be "
            "read without running its code. Convert it once to safetensors (see docs/text-encoders.md) "
            "or use open_clip's 'open_clip_model.safetensors'."
        )
    try:
        # Memory-mapped (zip format only) so that the vision tower's tensors are never read in.
        loaded = torch.load(path, map_location="cpu", weights_only=True, mmap=is_zip)
    except Exception as error:
        raise TextEncoderWeightsError(
            f"{path}: not a readable torch state dict ({error})."
        ) from error
    if isinstance(loaded, Mapping) and isinstance(loaded.get("state_dict"), Mapping):
        loaded = loaded["state_dict"]
    if not isinstance(loaded, Mapping):
        raise TextEncoderWeightsError(
            f"{path} holds a {type(loaded).__name__}, expected a state dict."
        )
    return {key: value for key, value in loaded.items() if isinstance(value, torch.Tensor)}


def _is_torchscript(path: Path) -> bool:
    """Return whether the zip file at ``path`` is a TorchScript archive (it holds compiled code)."""
    with zipfile.ZipFile(path) as archive:
        return any(
            name.endswith("constants.pkl") or "/code/" in name for name in archive.namelist()
        )


def _tower_key(key: str) -> str | None:
    """Return the ``TextTransformer`` name of a CLIP checkpoint key, or None if it is not text."""
    key = key.removeprefix("module.")
    if key.startswith("text."):
        return key.removeprefix("text.")
    if key.startswith("visual.") or key in _NON_TOWER_KEYS:
        return None
    return key


def _state_digest(items: Iterable[tuple[str, torch.Tensor]]) -> str:
    """Return the sha256 of the names and float32 values of a state dict's tensors."""
    digest = hashlib.sha256()
    for key, tensor in sorted(items, key=lambda item: item[0]):
        digest.update(key.encode())
        digest.update(tensor.detach().float().contiguous().cpu().numpy())
    return digest.hexdigest()


def _preview(keys: list[str], count: int = 5) -> str:
    """Return the first ``count`` of ``keys`` for a message, saying how many more there are."""
    shown = ", ".join(keys[:count]) or "none"
    return f"[{shown}{f', ... {len(keys) - count} more' if len(keys) > count else ''}]"
