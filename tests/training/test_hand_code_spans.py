"""Span codes of the per-hand text reader (``DenoiserConfig.hand_code_spans``): which tokens get
which span's code, what the summary head reads, and a tiny training run of the recipe."""

import pytest
import torch

from both2hands.checkpoint import load_model_folder
from both2hands.models import DenoiserConfig
from both2hands.motion.demo import demo_motion
from both2hands.text import TinyClipTextEncoder
from both2hands.training import train

ENCODER = TinyClipTextEncoder()
TEXTS = ["make a fist then spread the fingers", "spread the fingers then make a fist"]


def test_a_token_gets_the_code_of_the_span_its_first_frame_is_in(reader_denoiser):
    denoiser = reader_denoiser(hand_code_spans=2)  # two frames a token
    codes = torch.arange(2 * 2 * 2 * 3, dtype=torch.float32).reshape(
        2, 2, 2, 3
    )  # (b, hand, span, d)
    padding = torch.zeros(2, 10, dtype=torch.bool)
    padding[1, 6:] = True  # the second window has 6 real frames
    tokens = denoiser._span_tokens(codes, 5, padding)  # tokens start at frames 0, 2, 4, 6, 8
    assert tokens.shape == (2, 5, 2, 3)
    # 10 real frames: start * 2 // 10 = 0 0 0 1 1; 6 real frames: 0 0 1 1 1 (the last span past
    # the real frames).
    for row, spans in ((0, [0, 0, 0, 1, 1]), (1, [0, 0, 1, 1, 1])):
        for token, span in enumerate(spans):
            torch.testing.assert_close(tokens[row, token], codes[row, :, span])


def test_blended_span_codes_change_between_the_span_centres(reader_denoiser):
    denoiser = reader_denoiser(hand_code_spans=2, hand_code_blend=True)  # two frames a token
    codes = torch.randn(2, 2, 2, 3)  # (b, hand, span, d)
    padding = torch.zeros(2, 10, dtype=torch.bool)
    padding[1, 6:] = True  # the second window has 6 real frames
    tokens = denoiser._span_tokens(codes, 5, padding)  # tokens [0, 2), [2, 4), ..: centres 1, 3, ..
    # 10 real frames, span centres at 2.5 and 7.5: u = c * 2 / 10 - 0.5 = -0.3, 0.1, 0.5, 0.9,
    # 1.3, clamped to [0, 1]. 6 real frames, centres 1.5 and 4.5: u = -1/6, 1/2, 7/6, .., clamped.
    for row, weights in ((0, [0, 0.1, 0.5, 0.9, 1]), (1, [0, 0.5, 1, 1, 1])):
        for token, weight in enumerate(weights):
            expected = (1 - weight) * codes[row, :, 0] + weight * codes[row, :, 1]
            torch.testing.assert_close(tokens[row, token], expected)
    # Four spans of 16 frames, one frame a token: u = (i + 0.5) / 4 - 0.5 for token i, so two
    # tokens either side of the middle of two centres share their codes alike.
    denoiser = reader_denoiser(
        hand_code_spans=4, hand_code_blend=True, frames_per_token=1, hand_tokens=True
    )
    codes = torch.randn(1, 2, 4, 3)
    tokens = denoiser._span_tokens(codes, 16, None)  # span centres at 2, 6, 10, 14
    torch.testing.assert_close(tokens[0, 0], codes[0, :, 0])  # before the first centre
    torch.testing.assert_close(tokens[0, 15], codes[0, :, 3])  # after the last
    torch.testing.assert_close(tokens[0, 7] + tokens[0, 8], codes[0, :, 1] + codes[0, :, 2])
    torch.testing.assert_close(tokens[0, 6], 0.875 * codes[0, :, 1] + 0.125 * codes[0, :, 2])
    with pytest.raises(ValueError, match="hand_code_blend blends the span codes"):
        reader_denoiser(hand_code_blend=True)


def test_each_span_reads_the_words_and_the_summary_head_reads_each_spans_code(reader_denoiser):
    denoiser = reader_denoiser(hand_code_spans=3, summary_head=True, summary_segments=3).eval()
    text = denoiser.encode_text(ENCODER, TEXTS)
    summary = denoiser.summarize(text)
    assert summary.shape == (2, 3, 30, 9)
    assert not torch.allclose(summary[:, 0], summary[:, 1])  # another span, another code
    # A dropped text leaves the spans nothing of the words: both texts give the same codes.
    _, words = denoiser._split_text(text)
    memory, mask = denoiser._memory(words, torch.tensor([True, True]))
    hands, spans = denoiser._read_hands(memory, mask)
    assert spans.shape == (2, 2, 3, 32)
    torch.testing.assert_close(spans[0], spans[1])
    torch.testing.assert_close(hands[0], hands[1])
    # Equal span identities give equal span codes, so equal summaries.
    with torch.no_grad():
        denoiser.span_embedding[2] = denoiser.span_embedding[0]
        again = denoiser.summarize(text)
    torch.testing.assert_close(again[:, 2], again[:, 0])


def test_the_forward_pass_adds_each_spans_code_to_its_tokens(reader_denoiser):
    denoiser = reader_denoiser(hand_code_spans=2).eval()
    text = denoiser.encode_text(ENCODER, TEXTS)
    noisy, steps = torch.randn(2, 8, 30, 9), torch.tensor([10, 500])
    before = denoiser(noisy, steps, text=text)
    with torch.no_grad():  # another identity of the second span changes the prediction
        denoiser.span_embedding[1] += 1.0
    assert not torch.allclose(denoiser(noisy, steps, text=text), before)


def test_span_codes_need_the_reader_and_match_the_summary_segments():
    with pytest.raises(
        ValueError, match="hand_code_spans must be 1, or more with hand_text_layers"
    ):
        DenoiserConfig(text_dim=16, text_tokens=12, hand_tokens=True, hand_code_spans=2)
    reader = dict(text_dim=16, text_tokens=12, hand_tokens=True, hand_text_layers=1)
    with pytest.raises(ValueError, match="summary_segments must equal it"):
        DenoiserConfig(**reader, hand_code_spans=2, summary_head=True, summary_segments=1)
    with pytest.raises(ValueError, match="hand_code_spans must be 1"):
        DenoiserConfig(**reader, hand_code_spans=0)


def test_the_span_code_recipe_trains_at_a_tiny_size(tmp_path, tiny_recipe):
    config = tiny_recipe("experiments/default_span_codes.yaml", tmp_path / "run")
    assert config.model.text_denoiser.hand_code_spans == 4
    model = train(config, [demo_motion(60), demo_motion(45)], show_progress=False)
    loaded = load_model_folder(model)
    assert loaded.config.text_denoiser.hand_code_spans == 4
    assert loaded.networks["text_denoiser"].span_embedding.shape == (4, 32)
