"""A BERT encoder's forward pass (inference only), for the packaged all-MiniLM-L6-v2 weights.

``transformers`` computes the same function (``tests/text/test_text_bert.py`` compares the two
on the packaged weights), but importing it walks its whole source tree, which takes longer than
a whole ``both2hands generate``. The forward pass of a post-LN BERT is short: embeddings, then
per layer ``LayerNorm(x + attention(x))`` and ``LayerNorm(x + FFN(x))`` with an erf GELU
(Devlin et al., "BERT", 2019, after Vaswani et al., 2017).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
import torch.nn.functional as F
from safetensors.torch import load_file

__all__ = ["BertConfig", "BertEncoder"]


@dataclass(frozen=True)
class BertConfig:
    """The sizes of a BERT encoder, as its ``config.json`` names them."""

    hidden_size: int
    num_hidden_layers: int
    num_attention_heads: int
    layer_norm_eps: float
    hidden_act: str = "gelu"
    position_embedding_type: str = "absolute"

    @classmethod
    def from_json(cls, config: dict) -> BertConfig:
        """Return the config of a Hugging Face ``BertModel`` ``config.json`` dict.

        Raises:
            ValueError: a variant this forward pass does not compute (another activation or
                relative position embeddings).
        """
        built = cls(**{name: config[name] for name in cls.__dataclass_fields__ if name in config})
        if built.hidden_act != "gelu" or built.position_embedding_type != "absolute":
            raise ValueError(
                f"unsupported BERT variant (hidden_act {built.hidden_act!r}, position embeddings "
                f"{built.position_embedding_type!r}); expected 'gelu' and 'absolute'."
            )
        return built


class BertEncoder:
    """The last hidden states of a BERT encoder whose weights lie in a ``model.safetensors``.

    Args:
        config: the encoder's sizes.
        weights: the ``BertModel`` state dict (names without a ``bert.`` prefix).
        device: where the weights and the computation live.
    """

    def __init__(
        self, config: BertConfig, weights: dict[str, torch.Tensor], device: torch.device
    ) -> None:
        self.config = config
        self._weights = {name: value.to(device) for name, value in weights.items()}
        self.device = device

    @classmethod
    def from_file(cls, config: BertConfig, path: Path, device: torch.device) -> BertEncoder:
        """Return the encoder with the weights of the safetensors file ``path``."""
        return cls(config, load_file(path), device)

    def _linear(self, name: str, x: torch.Tensor) -> torch.Tensor:
        return F.linear(x, self._weights[f"{name}.weight"], self._weights[f"{name}.bias"])

    def _layer_norm(self, name: str, x: torch.Tensor) -> torch.Tensor:
        return F.layer_norm(
            x,
            x.shape[-1:],
            self._weights[f"{name}.weight"],
            self._weights[f"{name}.bias"],
            self.config.layer_norm_eps,
        )

    def __call__(self, token_ids: torch.Tensor, attention_mask: torch.Tensor) -> torch.Tensor:
        """Return the last hidden states ``(batch, tokens, hidden)``.

        ``token_ids`` and ``attention_mask`` are ``(batch, tokens)``; the mask is 1 on real tokens
        and 0 on padding, which no token attends to (rows at padding are computed but meaningless).
        """
        weights, heads = self._weights, self.config.num_attention_heads
        batch, length = token_ids.shape
        # 1. Embeddings: word + position + segment 0, then LayerNorm.
        x = (
            weights["embeddings.word_embeddings.weight"][token_ids]
            + weights["embeddings.position_embeddings.weight"][:length]
            + weights["embeddings.token_type_embeddings.weight"][0]
        )
        x = self._layer_norm("embeddings.LayerNorm", x)
        keep = attention_mask.bool()[:, None, None, :]
        for index in range(self.config.num_hidden_layers):
            prefix = f"encoder.layer.{index}"
            # 2. Multi-head self-attention over the real tokens, residual, post-LN.
            q, k, v = (
                self._linear(f"{prefix}.attention.self.{name}", x)
                .view(batch, length, heads, -1)
                .transpose(1, 2)
                for name in ("query", "key", "value")
            )
            context = F.scaled_dot_product_attention(q, k, v, attn_mask=keep)
            context = context.transpose(1, 2).reshape(batch, length, -1)
            attended = self._linear(f"{prefix}.attention.output.dense", context)
            x = self._layer_norm(f"{prefix}.attention.output.LayerNorm", attended + x)
            # 3. Feed-forward with the exact (erf) GELU, residual, post-LN.
            hidden = F.gelu(self._linear(f"{prefix}.intermediate.dense", x))
            x = self._layer_norm(
                f"{prefix}.output.LayerNorm", self._linear(f"{prefix}.output.dense", hidden) + x
            )
        return x
