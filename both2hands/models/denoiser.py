"""The transformer denoiser of BOTH2Hands (§4.1–4.2), in its body- and text-conditioned forms.

Body-to-hand (eq. 5): each frame token embeds ``cat(X_B^t, C_B)``, the noisy global hands next to
the clean global body. Text-to-hand (eq. 9): frame tokens embed the noisy local hands ``x_T^t``
and the text embedding is added to the timestep embedding, forming one prefix token (MDM).
Beyond the paper, a text denoiser with ``text_tokens > 0`` also attends to the text encoder's
per-token features: every layer is then a decoder layer whose frames cross-attend to the words
(after their self-attention), so that it can bind words such as "left" and "fist" to each other
instead of reading them from one pooled vector, where "left hand fist, right hand relaxed" and
"right hand fist, left hand relaxed" are nearly the same. With ``text_layers > 0``, trainable
self-attention layers first run over the words (and the null slot), so that the words can
exchange what they refer to ("left" with "fist") before the frames read them.
With ``hand_tokens``, each hand is its own token (per ``frames_per_token`` frames) carrying a
learned hand-identity embedding, so that a left-hand token's attention to the words can ask what
is said of the left hand; the hands exchange through the same self-attention. With
``frames_per_token = 2`` the sequence stays as long as one token per frame.
With ``hand_text_layers > 0`` as well, a small reader first asks the words once per hand: the
two hand identities are the queries of its decoder layers, and what each reads (a per-hand code)
is added to all of that hand's tokens, so that the frame tokens start from what the text asks of
their hand instead of each having to find it among the words.
With ``timing_bins`` as well, each hand is told when it moves: the window is cut into that many
equal spans of time, and the span holding the centroid of the hand's motion energy
(``activity_bins``) gives the hand a centre time; each of the hand's tokens gets a learned
projection of the sinusoidal features of its own time minus that centre, so that every token
reads how far it is from when its hand moves. In training the bin is the ground truth's; a
timing head on the hand's code learns its distribution given the text, and sampling draws each
hand's bin from it once and holds it over the steps. A text fixes what a hand does, not when it
starts, and a denoiser that must find the timing in the noise makes, for every seed, the average
over all timings (a held hand); told the timing, it can make one motion at that time. (Told as
one vector added to all of the hand's tokens, the same for every frame, the timing was ignored.)
Both predict the clean hands. Which conditions a denoiser takes is its configuration
(``body_joints``, ``text_dim``), not a model-type flag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from einops import rearrange
from torch import nn

from both2hands.config import check_timing_temperature
from both2hands.models.layers import (
    SIZE_LIMITS,
    SinusoidalPositionalEncoding,
    TimestepEmbedding,
    check_sizes,
    decoder_inference,
    sinusoidal_embedding,
)
from both2hands.text.base import token_padding_mask

__all__ = ["DenoiserConfig", "HandDenoiser", "activity_bins"]


def _check_dependent(name: str, value: float, needs: dict[str, int | bool]) -> None:
    """Refuse a negative option ``name``, or a positive one while a field it ``needs`` is unset."""
    if value < 0 or (value and not all(needs.values())):
        wanted = " and ".join(
            key if isinstance(v, bool) else f"{key} > 0" for key, v in needs.items()
        )
        got = ", ".join(f"{key}={v}" for key, v in needs.items())
        raise ValueError(
            f"{name} must be 0, or positive with {wanted}, got {name}={value} with {got}."
        )


@dataclass(frozen=True)
class DenoiserConfig:
    """Sizes of a hand denoiser (paper: 4 layers, width 512, 4 heads)."""

    hand_joints: int = 30
    feature_dim: int = 9
    body_joints: int = 0
    """Joints of the clean body condition concatenated per frame (22 for the body branch, 0 for none)."""
    text_dim: int = 0
    """Width of the text embedding added to the timestep token (0 for no text condition)."""
    text_tokens: int = 0
    """Per-token text features the denoiser attends to (0: the pooled embedding only, as the paper)."""
    text_layers: int = 0
    """Trainable transformer layers over the word tokens before the frames attend to them (0: the
    frozen encoder's token features, projected, are the memory). Needs ``text_tokens``."""
    hand_tokens: bool = False
    """One token per hand (left, right) instead of one token holding both hands (the paper)."""
    frames_per_token: int = 1
    """Consecutive frames one token holds (1: one token per frame, as the paper)."""
    hand_text_layers: int = 0
    """Decoder layers of the per-hand text reader (0: none). Needs ``hand_tokens`` and
    ``text_tokens``."""
    summary_head: bool = False
    """A linear head that predicts each hand's mean local features over the window from that
    hand's code alone (``summarize``), for an auxiliary stage-1 loss whose weight is a training
    option (``stage1.summary_loss`` of the recipe). Needs ``hand_text_layers``."""
    summary_segments: int = 1
    """Equal spans of each window's real frames the summary head predicts the mean of, in order
    (1: the whole window), so that a hand's code must tell what it does first and what last."""
    hand_code_spans: int = 1
    """Equal spans of each window's real frames that get a code of their own from the per-hand
    reader (1: none beyond the hand's code): each hand then reads the words once more per span,
    and the code of a span is added to that hand's tokens in the span, so that what a text says
    comes first can reach the first frames directly. With ``summary_head``, the head then
    predicts each span's mean from that span's code (``summary_segments`` must equal it). Needs
    ``hand_text_layers``."""
    hand_code_blend: bool = False
    """With ``hand_code_spans``, give each token its span codes blended linearly between the
    centres of the spans around the token's centre (a token before the first centre or after the
    last gets that span's code alone), so that the code a hand's frames are told changes as
    gradually as a motion does; off, each token gets the code of the span its first frame is in
    and the code changes at once at a span's boundary."""
    timing_bins: int = 0
    """Spans of the window a hand's activity time is told in, with a timing head that predicts
    it from the hand's code (0: none). Needs ``hand_text_layers``; trained by
    ``stage1.timing_loss``."""
    timing_temperature: float = 1.0
    """How sampling draws each hand's activity bin from the timing head (with ``timing_bins``):
    from its distribution with the logits divided by this temperature (1: as learned); 0 takes
    the most likely bin, so one text always gets its typical timing."""
    output_smoothing: int = 0
    """Kernel (odd, frames) of a learned depthwise temporal convolution over the output, started as
    a binomial smoother, so that frames of neighbouring tokens agree (0: none, as the paper)."""
    skip_connection: bool = False
    """Add ``sqrt(ᾱ_t) S(x_t)`` to the network's x0 prediction, S a linear decoding of the noisy
    tokens' input embedding back to their frames (started at zero, so training begins from the
    network alone). At low noise the prediction can then pass the detail of ``x_t`` through,
    which the network's width cannot carry through its layers; decoding the embedding, not the
    raw input, keeps the path inside what the network sees, so that the network can cancel the
    noise the path carries (a raw ``sqrt(ᾱ_t) x_t`` path would leave the noise of every input
    direction the embedding drops in every sample). The network needs the schedule's ᾱ
    (``HandDenoiser(config, alphas_cumprod)``)."""
    skip_detail_scale: float | None = None
    """With ``skip_connection``, the path's gate: None gives ``sqrt(ᾱ_t)``; a value s0 gives
    Wiener's gate for a detail of deviation s, ``s² sqrt(ᾱ_t) / (s² ᾱ_t + 1 - ᾱ_t)`` (the
    posterior mean's share of ``x_t`` for a Gaussian detail of variance s² under noise of variance
    ``(1 - ᾱ_t) / ᾱ_t``), with one s per hand joint and feature, learned and started at s0. At
    s = 1 the two gates are equal; a smaller s closes the path where the noise outgrows the
    detail, so that passing the input costs nothing at high noise."""
    skip_smoothed: bool = False
    """With ``skip_connection`` and ``output_smoothing``: add the path before the temporal
    layer, so that it smooths the decoding as it smooths the network's output (False: after
    it)."""
    latent_dim: int = 512
    num_layers: int = 4
    num_heads: int = 4
    ff_dim: int = 1024
    dropout: float = 0.1
    condition_dropout: float = 0.1
    """Training probability of replacing the text embedding by a learned null (for guidance)."""
    max_frames: int = 1024

    def __post_init__(self) -> None:
        check_sizes(self, tuple(name for name in SIZE_LIMITS if hasattr(self, name)))
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout}.")
        if self.latent_dim % self.num_heads:
            raise ValueError(
                f"latent_dim {self.latent_dim} is not divisible by num_heads {self.num_heads}."
            )
        _check_dependent("text_tokens", self.text_tokens, {"text_dim": self.text_dim})
        _check_dependent("text_layers", self.text_layers, {"text_tokens": self.text_tokens})
        _check_dependent(
            "hand_text_layers",
            self.hand_text_layers,
            {"hand_tokens": self.hand_tokens, "text_tokens": self.text_tokens},
        )
        if self.summary_head and not self.hand_text_layers:
            raise ValueError(
                "summary_head reads the per-hand codes: it needs hand_text_layers > 0, got "
                f"hand_text_layers={self.hand_text_layers}."
            )
        if self.summary_segments < 1 or (self.summary_segments > 1 and not self.summary_head):
            raise ValueError(
                "summary_segments must be 1, or more with summary_head, got "
                f"summary_segments={self.summary_segments} (summary_head={self.summary_head})."
            )
        if self.hand_code_spans < 1 or (self.hand_code_spans > 1 and not self.hand_text_layers):
            raise ValueError(
                "hand_code_spans must be 1, or more with hand_text_layers > 0, got "
                f"hand_code_spans={self.hand_code_spans} (hand_text_layers={self.hand_text_layers})."
            )
        if self.hand_code_blend and self.hand_code_spans < 2:
            raise ValueError(
                "hand_code_blend blends the span codes: it needs hand_code_spans > 1, got "
                f"hand_code_spans={self.hand_code_spans}."
            )
        spans_summary = self.hand_code_spans > 1 and self.summary_head
        if spans_summary and self.summary_segments != self.hand_code_spans:
            raise ValueError(
                "with hand_code_spans the summary head reads each span's code: "
                f"summary_segments must equal it, got summary_segments={self.summary_segments} "
                f"and hand_code_spans={self.hand_code_spans}."
            )
        if self.timing_bins and not self.hand_text_layers:
            raise ValueError(
                "timing_bins is told through the per-hand codes: it needs hand_text_layers > 0, "
                f"got hand_text_layers={self.hand_text_layers}."
            )
        check_timing_temperature(self.timing_temperature)
        if self.skip_detail_scale is not None:
            if not self.skip_connection:
                raise ValueError(
                    "skip_detail_scale sets the skip connection's gate: it needs "
                    "skip_connection: true."
                )
            if not self.skip_detail_scale > 0:
                raise ValueError(
                    f"skip_detail_scale (the starting deviation of the detail the skip "
                    f"connection passes) must be positive, got {self.skip_detail_scale}."
                )
        if self.skip_smoothed and not (self.skip_connection and self.output_smoothing):
            raise ValueError(
                "skip_smoothed adds the skip connection before the temporal layer: it needs "
                f"skip_connection: true and output_smoothing > 0, got skip_connection="
                f"{self.skip_connection}, output_smoothing={self.output_smoothing}."
            )
        if self.output_smoothing and self.output_smoothing % 2 == 0:
            raise ValueError(
                f"output_smoothing must be 0 or an odd kernel size, got {self.output_smoothing}."
            )
        if self.hand_tokens and self.hand_joints % 2:
            raise ValueError(
                f"hand_tokens splits the joints into two hands: hand_joints must be even, got "
                f"{self.hand_joints}."
            )
        if not 0.0 <= self.condition_dropout < 1.0:
            raise ValueError(f"condition_dropout must be in [0, 1), got {self.condition_dropout}.")


class HandDenoiser(nn.Module):
    """Predicts clean hand features ``(batch, frames, 30, 9)`` from noisy ones at timestep t."""

    def __init__(self, config: DenoiserConfig, alphas_cumprod: torch.Tensor | None = None) -> None:
        super().__init__()
        self.config = config
        if config.skip_connection:
            if alphas_cumprod is None:
                raise ValueError(
                    "A denoiser with skip_connection needs the schedule: pass alphas_cumprod "
                    "(DiffusionConfig.alphas_cumprod())."
                )
            # Not saved with the weights: the model config's diffusion section sets it.
            self.register_buffer("alphas_cumprod", alphas_cumprod.float(), persistent=False)
        joints_per_token = config.hand_joints // self.tokens_per_patch
        hand_width = joints_per_token * config.feature_dim * config.frames_per_token
        body_width = config.body_joints * config.feature_dim * config.frames_per_token
        self.input_embedding = nn.Linear(hand_width + body_width, config.latent_dim)
        if config.output_smoothing:
            self.output_smoothing = _binomial_smoother(
                config.hand_joints * config.feature_dim, config.output_smoothing
            )
        if config.hand_tokens:
            self.hand_embedding = nn.Parameter(torch.randn(2, config.latent_dim) * 0.5)
        self.timestep_embedding = TimestepEmbedding(config.latent_dim)
        if config.text_dim:
            self.text_projection = nn.Linear(config.text_dim, config.latent_dim)
            self.null_text = nn.Parameter(torch.zeros(config.text_dim))
            # Sentence embeddings of one domain share most of their direction (mean cosine 0.6
            # for the synthetic descriptions with MiniLM); standardising each dimension over the
            # training texts lets the projection see their differences. Set by
            # ``set_text_statistics``; saved with the weights.
            self.register_buffer("text_shift", torch.zeros(config.text_dim))
            self.register_buffer("text_scale", torch.ones(config.text_dim))
        if config.text_tokens:
            self.token_norm = nn.LayerNorm(config.text_dim)
            self.token_projection = nn.Linear(config.text_dim, config.latent_dim)
            self.token_positions = SinusoidalPositionalEncoding(
                config.latent_dim, config.text_tokens
            )
            # A memory slot that is never masked: a dropped text (guidance null) or a batch
            # row of padding only still has something to attend to.
            self.null_word = nn.Parameter(torch.zeros(config.latent_dim))
        self.positional_encoding = SinusoidalPositionalEncoding(
            config.latent_dim, config.max_frames + 1
        )
        sizes = (config.latent_dim, config.num_heads, config.ff_dim, config.dropout)
        if config.text_layers:
            word_layer = nn.TransformerEncoderLayer(*sizes, activation="gelu", batch_first=True)
            self.word_encoder = nn.TransformerEncoder(
                word_layer, config.text_layers, enable_nested_tensor=False
            )
        if config.hand_text_layers:
            reader_layer = nn.TransformerDecoderLayer(*sizes, activation="gelu", batch_first=True)
            self.hand_reader = nn.TransformerDecoder(reader_layer, config.hand_text_layers)
        if config.summary_head:
            joints_per_hand = config.hand_joints // 2
            # One span's mean from each span's code, or every span's from the hand's code.
            outputs = 1 if config.hand_code_spans > 1 else config.summary_segments
            self.summary_head = nn.Linear(
                config.latent_dim, outputs * joints_per_hand * config.feature_dim
            )
        if config.hand_code_spans > 1:
            self.span_embedding = nn.Parameter(
                torch.randn(config.hand_code_spans, config.latent_dim) * 0.5
            )
        if config.timing_bins:
            # Bin ``timing_bins`` is "timing unknown": what a caller that tells none gets, and
            # what training gives with the text's dropout probability; its tokens all get
            # ``unknown_timing``.
            self.timing_projection = nn.Linear(config.latent_dim, config.latent_dim)
            self.unknown_timing = nn.Parameter(torch.randn(config.latent_dim) * 0.5)
            self.timing_head = nn.Linear(config.latent_dim, config.timing_bins)
        if config.text_tokens:
            layer = nn.TransformerDecoderLayer(*sizes, activation="gelu", batch_first=True)
            self.transformer = nn.TransformerDecoder(layer, config.num_layers)
        else:
            layer = nn.TransformerEncoderLayer(*sizes, activation="gelu", batch_first=True)
            self.transformer = nn.TransformerEncoder(
                layer, config.num_layers, enable_nested_tensor=False
            )
        self.output = nn.Linear(config.latent_dim, hand_width)
        if config.skip_connection:
            self.skip_decoder = nn.Linear(config.latent_dim, hand_width, bias=False)
            nn.init.zeros_(self.skip_decoder.weight)
            if config.skip_detail_scale is not None:
                start = math.log(config.skip_detail_scale)
                self.skip_log_scale = nn.Parameter(
                    torch.full((config.hand_joints, config.feature_dim), start)
                )

    @property
    def tokens_per_patch(self) -> int:
        """Return how many tokens a patch of frames becomes: 2 with ``hand_tokens``, else 1."""
        return 2 if self.config.hand_tokens else 1

    @property
    def uses_body(self) -> bool:
        """Return whether the denoiser takes a body condition."""
        return self.config.body_joints > 0

    @property
    def uses_text(self) -> bool:
        """Return whether the denoiser takes a text condition."""
        return self.config.text_dim > 0

    @property
    def uses_text_tokens(self) -> bool:
        """Return whether the text input is ``encode_tokens`` output ``(batch, 1 + L, dim)``."""
        return self.config.text_tokens > 0

    def encode_text(self, encoder, texts: list[str]) -> torch.Tensor:
        """Return the text input this denoiser takes for ``texts``, computed by ``encoder``."""
        if not self.uses_text:
            raise ValueError("This denoiser takes no text.")
        if self.uses_text_tokens:
            return encoder.encode_tokens(texts, self.config.text_tokens)
        return encoder.encode(texts)

    @torch.no_grad()
    def set_text_statistics(self, embeddings: torch.Tensor) -> None:
        """Standardise text inputs with the mean and std of ``embeddings`` ``(texts, text_dim)``.

        For a token denoiser, ``embeddings`` may be its ``(texts, 1 + L, dim)`` input; the
        statistics are those of the sentence embeddings (row 0).
        """
        if not self.uses_text:
            raise ValueError("This denoiser takes no text.")
        if embeddings.dim() == 3:
            embeddings = embeddings[:, 0]
        embeddings = embeddings.float()
        self.text_shift.copy_(embeddings.mean(0))
        self.text_scale.copy_(embeddings.std(0, unbiased=False).clamp_min(1e-4))
        self.null_text.copy_(embeddings.mean(0))

    def forward(
        self,
        noisy_hands: torch.Tensor,
        timesteps: torch.Tensor,
        body: torch.Tensor | None = None,
        text: torch.Tensor | None = None,
        padding_mask: torch.Tensor | None = None,
        drop_text: torch.Tensor | None = None,
        timing: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Return the predicted clean hands ``(batch, frames, 30, 9)``.

        Args:
            noisy_hands: ``(batch, frames, 30, 9)`` hands at noise level ``timesteps``.
            timesteps: ``(batch,)`` integer diffusion steps.
            body: ``(batch, frames, 22, 9)`` clean global body ``C_B`` (body-conditioned form).
            text: ``(batch, text_dim)`` sentence embeddings (text-conditioned form); with
                ``text_tokens``, ``(batch, 1 + text_tokens, text_dim)`` from ``encode_tokens``.
            padding_mask: ``(batch, frames)`` True where a frame is padding.
            drop_text: ``(batch,)`` True where the text is replaced by the learned null embedding
                (classifier-free guidance); by default sampled with ``condition_dropout`` in
                training and never at inference.
            timing: ``(batch, 2)`` integer activity bins of the left and right hand
                (``activity_bins``; ``timing_bins`` means unknown), with ``timing_bins``; None:
                unknown. In training a given bin is replaced by unknown with the text's dropout
                probability.
        """
        batch, frames = noisy_hands.shape[:2]
        if self.uses_body and body is None:
            raise ValueError("This denoiser is body-conditioned: pass body (batch, frames, 22, 9).")
        tokens, mask = self._frame_tokens(
            noisy_hands, body if self.uses_body else None, padding_mask
        )
        prefix = self.timestep_embedding(timesteps.expand(batch))
        words = None
        if self.uses_text:
            if text is None:
                raise ValueError("This denoiser is text-conditioned: pass text (batch, text_dim).")
            if drop_text is None and self.training and self.config.condition_dropout > 0:
                drop_text = torch.rand(batch, device=text.device) < self.config.condition_dropout
            if self.uses_text_tokens:
                text, words = self._split_text(text)
            elif text.dim() != 2:
                raise ValueError(
                    f"This denoiser takes sentence embeddings (batch, {self.config.text_dim}), got "
                    f"text of shape {tuple(text.shape)}."
                )
            if drop_text is not None:
                text = torch.where(drop_text[:, None], self.null_text.to(text.dtype), text)
            prefix = prefix + self.text_projection((text - self.text_shift) / self.text_scale)
        memory = None
        if words is not None:
            memory, memory_mask = self._memory(words, drop_text)
        hand_codes = span_codes = None
        if self.config.hand_text_layers:
            hand_codes, span_codes = self._read_hands(memory, memory_mask)
        timing_codes = None
        if self.config.timing_bins:
            timing_codes = self._timing_codes(timing, tokens.shape[1], padding_mask, batch)
        if span_codes is not None:
            spans = self._span_tokens(span_codes, tokens.shape[1], padding_mask)
            timing_codes = spans if timing_codes is None else timing_codes + spans
        embedded = self.input_embedding(tokens)
        sequence = self._sequence(prefix, embedded, hand_codes, timing_codes)
        if mask is not None:
            mask = torch.cat((mask.new_zeros(batch, 1), mask), dim=1)
        if memory is not None:
            hidden = self._decode(self.transformer, sequence, memory, mask, memory_mask)
        else:
            hidden = self.transformer(sequence, src_key_padding_mask=mask)
        output = self._frames(self.output(hidden[:, 1:]), frames)
        if self.config.skip_smoothed:
            output = output + self._skip_path(embedded, timesteps, frames)
        if self.config.output_smoothing:
            output = self._smooth(output, padding_mask)
        if self.config.skip_connection and not self.config.skip_smoothed:
            output = output + self._skip_path(embedded, timesteps, frames)
        return output

    def _skip_path(
        self, embedded: torch.Tensor, timesteps: torch.Tensor, frames: int
    ) -> torch.Tensor:
        """Return the skip connection's term ``(batch, frames, 30, 9)``: the gated linear
        decoding of the tokens' input embedding ``embedded`` ``(batch, patches, hands, latent)``."""
        batch = embedded.shape[0]
        alpha_bar = self.alphas_cumprod[timesteps.long().expand(batch)][:, None, None, None]
        passed = self.skip_decoder(rearrange(embedded, "b n h d -> b (n h) d"))
        return self._skip_gate(alpha_bar) * self._frames(passed, frames)

    def _skip_gate(self, alpha_bar: torch.Tensor) -> torch.Tensor:
        """Return the skip connection's gate at ``alpha_bar`` ``(batch, 1, 1, 1)``: ``sqrt(ᾱ)``,
        or Wiener's ``s² sqrt(ᾱ) / (s² ᾱ + 1 - ᾱ)`` ``(batch, 1, 30, 9)`` with
        ``skip_detail_scale``."""
        if self.config.skip_detail_scale is None:
            return alpha_bar.sqrt()
        detail = torch.exp(2 * self.skip_log_scale)
        return detail * alpha_bar.sqrt() / (detail * alpha_bar + 1 - alpha_bar)

    def _frames(self, per_token: torch.Tensor, frames: int) -> torch.Tensor:
        """Return per-token outputs ``(batch, patches * hands, width)`` as frames
        ``(batch, frames, 30, 9)``."""
        return rearrange(
            per_token,
            "b (n h) (p j f) -> b (n p) (h j) f",
            h=self.tokens_per_patch,
            p=self.config.frames_per_token,
            f=self.config.feature_dim,
        )[:, :frames]

    def _smooth(self, output: torch.Tensor, padding_mask: torch.Tensor | None) -> torch.Tensor:
        """Return ``output`` ``(batch, frames, joints, 9)`` through the temporal convolution.

        Beyond each end of the sequence (its first frame, its last real frame before any
        padding) the convolution reads the sequence mirrored about that end frame, so nothing
        leaks in from padding. Mirroring, not repeating the end frame: a frame-to-frame
        alternation, which the binomial kernel cancels inside the sequence, is then cancelled at
        the ends too; repeated end frames let half of it through there, a jump on the first and
        the last frame of every generated clip.
        """
        batch, frames, joints, features = output.shape
        half = self.config.output_smoothing // 2
        last = torch.full((batch,), frames - 1, device=output.device)
        if padding_mask is not None:
            last = (~padding_mask).sum(1).clamp_min(1) - 1  # (batch,) last real frame
        reach = torch.arange(-half, frames + half, device=output.device).abs()  # mirrored start
        index = torch.where(reach > last[:, None], 2 * last[:, None] - reach, reach)
        index = index.clamp(min=0).minimum(last[:, None])  # sequences shorter than the kernel
        extended = output.gather(1, index[:, :, None, None].expand(-1, -1, joints, features))
        smoothed = self.output_smoothing(rearrange(extended, "b t j f -> b (j f) t"))
        return rearrange(smoothed, "b (j f) t -> b t j f", j=joints, f=features)

    def summarize(self, text: torch.Tensor, drop_text: torch.Tensor | None = None) -> torch.Tensor:
        """Return the summary head's prediction ``(batch, summary_segments, hand_joints,
        feature_dim)``: each hand's mean local features over each span of the window, read from
        its code alone (``summary_head``)."""
        if not self.config.summary_head:
            raise ValueError("This denoiser has no summary head (summary_head is false).")
        _, words = self._split_text(text)
        memory, memory_mask = self._memory(words, drop_text)
        hand_codes, span_codes = self._read_hands(memory, memory_mask)
        # (batch, 2, S * j * f) from the hand's code, or (batch, 2, S, j * f) from the spans'.
        summary = self.summary_head(hand_codes if span_codes is None else span_codes)
        config = self.config
        per_hand = summary.reshape(
            text.shape[0], 2, config.summary_segments, config.hand_joints // 2, config.feature_dim
        )
        return rearrange(per_hand, "b h s j f -> b s (h j) f")

    def timing_logits(
        self, text: torch.Tensor, drop_text: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Return the timing head's logits ``(batch, 2, timing_bins)``: each hand's activity bin
        given the text, read from its code alone (``timing_bins``)."""
        if not self.config.timing_bins:
            raise ValueError("This denoiser has no timing head (timing_bins is 0).")
        _, words = self._split_text(text)
        memory, memory_mask = self._memory(words, drop_text)
        return self.timing_head(self._hand_codes(memory, memory_mask))

    @torch.no_grad()
    def sample_timing(
        self,
        text: torch.Tensor,
        generator: torch.Generator | None = None,
        temperature: float | None = None,
    ) -> torch.Tensor:
        """Return activity bins ``(batch, 2)`` drawn from the timing head given ``text`` at
        ``temperature`` (None: ``timing_temperature``; 0: its most likely bins, and nothing is
        drawn from ``generator``)."""
        logits = self.timing_logits(text).float()
        if temperature is None:
            temperature = self.config.timing_temperature
        if temperature == 0:
            return logits.argmax(-1)
        probabilities = (logits / temperature).softmax(-1)
        drawn = torch.multinomial(probabilities.flatten(0, 1), 1, generator=generator)
        return drawn.reshape(text.shape[0], 2)

    def _timing_codes(
        self,
        timing: torch.Tensor | None,
        patches: int,
        padding_mask: torch.Tensor | None,
        batch: int,
    ) -> torch.Tensor:
        """Return what each token is told of its hand's timing ``(batch, patches, 2, latent)``:
        the projected sinusoidal features of the token's patch index minus the hand's centre
        (the middle of its bin, in patches of the real frames), or ``unknown_timing``."""
        unknown = self.config.timing_bins
        device = self.unknown_timing.device
        if timing is None:
            timing = torch.full((batch, 2), unknown, dtype=torch.long, device=device)
        elif timing.shape != (batch, 2):
            raise ValueError(
                f"timing holds one bin per hand: pass shape ({batch}, 2), got {tuple(timing.shape)}."
            )
        elif self.training and self.config.condition_dropout > 0:
            dropped = torch.rand(batch, 2, device=device) < self.config.condition_dropout
            timing = timing.masked_fill(dropped, unknown)
        timing = timing.long().clamp(0, unknown)
        frames = torch.full((batch,), patches * self.config.frames_per_token, device=device)
        if padding_mask is not None:
            frames = (~padding_mask).sum(1).clamp_min(1)
        centre = (timing + 0.5) / unknown * frames[:, None] / self.config.frames_per_token
        # Patch i holds frames from i * p; its middle is i + (p - 1) / (2p) patches in.
        middle = torch.arange(patches, device=device) + 0.5 - 0.5 / self.config.frames_per_token
        offsets = middle[None, :, None] - centre[:, None, :]  # (batch, patches, 2)
        features = sinusoidal_embedding(offsets, self.config.latent_dim)
        told = self.timing_projection(features)
        known = (timing < unknown)[:, None, :, None]
        return torch.where(known, told, self.unknown_timing.to(told.dtype))

    def _hand_codes(self, memory: torch.Tensor, memory_mask: torch.Tensor) -> torch.Tensor:
        """Return the per-hand reader's codes ``(batch, 2, latent)`` (left, right)."""
        return self._read_hands(memory, memory_mask)[0]

    def _read_hands(
        self, memory: torch.Tensor, memory_mask: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Return the per-hand reader's codes ``(batch, 2, latent)`` and, with
        ``hand_code_spans``, its span codes ``(batch, 2, spans, latent)`` (else None), read in
        one pass: the span queries are the hand's identity plus the span's."""
        queries = self.hand_embedding.to(memory.dtype)
        spans = self.config.hand_code_spans
        if spans > 1:
            span_queries = self.hand_embedding[:, None] + self.span_embedding[None]
            queries = torch.cat((queries, span_queries.flatten(0, 1).to(memory.dtype)))
        batch = memory.shape[0]
        codes = self._decode(
            self.hand_reader, queries.expand(batch, -1, -1), memory, None, memory_mask
        )
        if spans == 1:
            return codes, None
        return codes[:, :2], codes[:, 2:].reshape(batch, 2, spans, -1)

    def _span_tokens(
        self, span_codes: torch.Tensor, patches: int, padding_mask: torch.Tensor | None
    ) -> torch.Tensor:
        """Return each token's span code ``(batch, patches, 2, latent)``: patch i, which starts at
        frame ``i * frames_per_token``, is in span ``start * spans // real frames`` (the last
        span past the real frames). With ``hand_code_blend``, the token's centre ``c`` (``start +
        frames_per_token / 2``, frame f spanning the time ``[f, f + 1)``) sits at ``u = c * spans
        / real frames - 0.5`` span centres, clamped to ``[0, spans - 1]``, and its code is the
        codes of spans ``floor(u)`` and ``floor(u) + 1`` weighted ``1 - frac(u)`` and
        ``frac(u)``."""
        batch, _, spans, width = span_codes.shape
        per_token = self.config.frames_per_token
        device = span_codes.device
        frames = torch.full((batch,), patches * per_token, device=device)
        if padding_mask is not None:
            frames = (~padding_mask).sum(1).clamp_min(1)
        starts = torch.arange(patches, device=device) * per_token

        def codes_of(span: torch.Tensor) -> torch.Tensor:  # (batch, patches) -> (b, p, 2, d)
            index = span[:, None, :, None].expand(-1, 2, -1, width)
            return span_codes.gather(2, index).transpose(1, 2)

        if not self.config.hand_code_blend:
            span = (starts[None] * spans // frames[:, None]).clamp_max(spans - 1)
            return codes_of(span)
        centres = starts.to(span_codes.dtype) + per_token / 2
        where = (centres[None] * spans / frames[:, None].to(span_codes.dtype) - 0.5).clamp(
            0, spans - 1
        )  # (batch, patches), in span centres
        low = where.floor().long().clamp_max(spans - 2)
        weight = (where - low.to(where.dtype))[..., None, None]
        return (1 - weight) * codes_of(low) + weight * codes_of(low + 1)

    def _memory(
        self, words: tuple[torch.Tensor, torch.Tensor], drop_text: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Return what the decoders attend to, ``(batch, 1 + words, latent)``: the null slot, then
        the embedded words; and its padding mask, where a dropped text hides all its words."""
        word_features, word_padding = words
        batch = word_features.shape[0]
        if drop_text is not None:
            word_padding = word_padding | drop_text[:, None]
        null = self.null_word.to(word_features.dtype).expand(batch, 1, -1)
        memory = torch.cat((null, word_features), dim=1)
        memory_mask = torch.cat((word_padding.new_zeros(batch, 1), word_padding), dim=1)
        if self.config.text_layers:
            # The null slot is never masked, so no row is empty; a dropped text's slot sees
            # only itself, so nothing of the text reaches the unconditional prediction.
            memory = self.word_encoder(memory, src_key_padding_mask=memory_mask)
        return memory, memory_mask

    def _decode(
        self,
        decoder: nn.TransformerDecoder,
        sequence: torch.Tensor,
        memory: torch.Tensor,
        mask: torch.Tensor | None,
        memory_mask: torch.Tensor,
    ) -> torch.Tensor:
        """Return ``decoder(sequence, memory)``: torch's in training, ``decoder_inference`` in eval."""
        if self.training:
            return decoder(
                sequence, memory, tgt_key_padding_mask=mask, memory_key_padding_mask=memory_mask
            )
        return decoder_inference(decoder, sequence, memory, mask, memory_mask)

    def _frame_tokens(
        self, hands: torch.Tensor, body: torch.Tensor | None, padding_mask: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Return the input tokens ``(batch, patches, hands, width)`` and their padding mask
        ``(batch, patches * hands)``: the frames cut into patches of ``frames_per_token`` (the
        last one padded), each patch one token, or two with ``hand_tokens`` (left, right)."""
        batch, frames = hands.shape[:2]
        per_token = self.config.frames_per_token
        extra = -frames % per_token
        if per_token > 1 and padding_mask is not None:
            # A patch can hold real and padded frames: its padded ones count as zeros, so that
            # what a caller leaves there (noise, another clip) does not reach the real ones.
            hands = hands.masked_fill(padding_mask[:, :, None, None], 0.0)
            if body is not None:
                body = body.masked_fill(padding_mask[:, :, None, None], 0.0)
        if extra:
            hands = nn.functional.pad(hands, (0, 0, 0, 0, 0, extra))
            if body is not None:
                body = nn.functional.pad(body, (0, 0, 0, 0, 0, extra))
            if padding_mask is None:
                padding_mask = torch.zeros(batch, frames, dtype=torch.bool, device=hands.device)
            padding_mask = nn.functional.pad(padding_mask, (0, extra), value=True)
        count = self.tokens_per_patch
        tokens = rearrange(hands, "b (n p) (h j) f -> b n h (p j f)", p=per_token, h=count)
        if body is not None:
            body = rearrange(body, "b (n p) j f -> b n 1 (p j f)", p=per_token)
            tokens = torch.cat((tokens, body.expand(-1, -1, count, -1)), dim=-1)
        mask = None
        if padding_mask is not None:
            # A patch is padding only where all of its frames are.
            mask = rearrange(padding_mask, "b (n p) -> b n p", p=per_token).all(-1)
            mask = mask.repeat_interleave(count, dim=1)
        return tokens, mask

    def _sequence(
        self,
        prefix: torch.Tensor,
        embedded: torch.Tensor,
        hand_codes: torch.Tensor | None = None,
        timing_codes: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Return the embedded sequence ``(batch, 1 + patches * hands, latent)``: the prefix, then
        each patch's tokens (left before right; their input embedding ``embedded``
        ``(batch, patches, hands, latent)``), with the patch's position (the prefix is 0) and,
        from the per-hand reader, their hand's code ``hand_codes`` ``(batch, 2, latent)``, and
        what each token is told of its hand's timing, ``timing_codes``
        ``(batch, patches, 2, latent)``."""
        if self.config.hand_tokens:
            embedded = embedded + self.hand_embedding.to(embedded.dtype)
        if hand_codes is not None:
            embedded = embedded + hand_codes[:, None].to(embedded.dtype)
        if timing_codes is not None:
            embedded = embedded + timing_codes.to(embedded.dtype)
        table = self.positional_encoding.rows(1 + embedded.shape[1], embedded.dtype)
        embedded = embedded + table[1:, None]
        return torch.cat(
            (prefix[:, None] + table[0], rearrange(embedded, "b n h d -> b (n h) d")), 1
        )

    def _split_text(
        self, text: torch.Tensor
    ) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
        """Return the sentence embedding and the embedded word tokens with their padding mask."""
        expected = (1 + self.config.text_tokens, self.config.text_dim)
        if text.dim() != 3 or tuple(text.shape[1:]) != expected:
            raise ValueError(
                f"This denoiser attends to {self.config.text_tokens} text tokens: pass text of shape "
                f"(batch, {expected[0]}, {expected[1]}) from encode_tokens, got {tuple(text.shape)}."
            )
        padding = token_padding_mask(text)
        # Only the longest text of the batch needs computing (token rows are left-aligned).
        length = max(int((~padding).sum(1).max()), 1)
        words = self.token_projection(self.token_norm(text[:, 1 : 1 + length].float()))
        words = self.token_positions(words.to(text.dtype))
        return text[:, 0], (words, padding[:, :length])


def activity_bins(
    hands: torch.Tensor, bins: int, padding_mask: torch.Tensor | None = None
) -> torch.Tensor:
    """Return each hand's activity bin ``(batch, 2)`` (left, right) of ``hands``
    ``(batch, frames, joints, features)``, the first half of the joints the left hand's.

    A hand's motion energy between frames t and t + 1 is its squared feature change, placed at
    t + 0.5; its centroid over the real frames, divided by their number, lies in (0, 1), and the
    bin is the one of ``bins`` equal spans that holds it. A hand that does not move is at 0.5.
    """
    batch, frames = hands.shape[:2]
    split = rearrange(hands, "b t (h j) f -> b t h (j f)", h=2).float()
    energy = (split[:, 1:] - split[:, :-1]).square().sum(-1)  # (batch, frames - 1, 2)
    length = torch.full((batch,), float(frames), device=hands.device)
    if padding_mask is not None:
        real = ~padding_mask
        energy = energy * (real[:, 1:] & real[:, :-1]).to(energy.dtype)[:, :, None]
        length = real.sum(1).to(energy.dtype).clamp_min(1.0)
    times = torch.arange(frames - 1, device=hands.device, dtype=energy.dtype) + 0.5
    total = energy.sum(1)
    centroid = (energy * times[None, :, None]).sum(1) / total.clamp_min(1e-12)
    centroid = torch.where(total > 0, centroid / length[:, None], torch.full_like(centroid, 0.5))
    return (centroid * bins).floor().long().clamp(0, bins - 1)


def _binomial_smoother(channels: int, kernel: int) -> nn.Conv1d:
    """Return a depthwise ``Conv1d`` over time whose every channel starts as the binomial filter
    of ``kernel`` taps (3: ``[1, 2, 1] / 4``), which cancels a frame-to-frame alternation."""
    conv = nn.Conv1d(channels, channels, kernel, groups=channels, bias=False)
    taps = torch.tensor([math.comb(kernel - 1, k) for k in range(kernel)], dtype=torch.float32)
    with torch.no_grad():
        conv.weight.copy_((taps / taps.sum()).expand(channels, 1, kernel))
    return conv
