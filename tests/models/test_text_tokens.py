"""Text denoisers that attend to word tokens (``DenoiserConfig.text_tokens``)."""

import pytest
import torch

from both2hands.models import DenoiserConfig
from both2hands.text import TinyClipTextEncoder
from both2hands.text.base import token_padding_mask

ENCODER = TinyClipTextEncoder()
TEXTS = ["make a fist", "wave with the left hand and then relax it"]


def test_encode_tokens_rows_are_the_sentence_embedding_then_the_tokens():
    full = ENCODER.encode_tokens(TEXTS, 40)
    assert full.shape == (2, 41, 16)
    torch.testing.assert_close(full[:, 0], ENCODER.encode(TEXTS), atol=0, rtol=0)
    # "make a fist" is 3 BPE tokens + start and end: 5 real rows, then exact zeros.
    lengths = (~token_padding_mask(full)).sum(1).tolist()
    assert lengths[0] == 5 and lengths[1] > 5
    assert (full[0, 6:] == 0).all() and (full[0, 1:6] != 0).any(dim=-1).all()
    # A shorter length keeps the first tokens unchanged.
    cut = ENCODER.encode_tokens(TEXTS, 3)
    torch.testing.assert_close(cut[:, 1:], full[:, 1:4], atol=0, rtol=0)
    with pytest.raises(ValueError, match="at least 1"):
        ENCODER.encode_tokens(TEXTS, 0)


# The words' own layers (text_layers) and the per-hand reader (hand_text_layers) are further
# paths from the words to the output; none may let padding or a dropped text's words in.
WORD_PATHS = [{}, {"text_layers": 1}, {"hand_tokens": True, "hand_text_layers": 1}]


@pytest.mark.parametrize("paths", WORD_PATHS)
def test_token_denoiser_reads_words_ignores_padding_and_hides_dropped_words(paths, small_denoiser):
    denoiser = small_denoiser(text_dim=16, text_tokens=12, **paths)
    text = denoiser.encode_text(ENCODER, TEXTS)
    assert text.shape == (2, 13, 16)
    noisy, steps = torch.randn(2, 20, 30, 9), torch.tensor([10, 600])
    with torch.no_grad():
        output = denoiser(noisy, steps, text=text)
        # The short text alone (less padding computed) gives the same output.
        alone = denoiser(noisy[:1], steps[:1], text=text[:1])
        torch.testing.assert_close(alone, output[:1], atol=1e-5, rtol=1e-5)
        # Changing one word feature changes the output...
        changed = text.clone()
        changed[0, 2] = torch.randn(16)
        assert (denoiser(noisy, steps, text=changed)[0] - output[0]).abs().max() > 1e-4
        # ...unless the text is dropped (the guidance null hides the words as well).
        drop = torch.tensor([True, False])
        dropped = denoiser(noisy, steps, text=text, drop_text=drop)
        torch.testing.assert_close(
            denoiser(noisy, steps, text=changed, drop_text=drop)[0], dropped[0], atol=0, rtol=0
        )


def test_text_input_shape_mismatch_is_a_clear_error(small_denoiser):
    noisy, steps = torch.randn(1, 5, 30, 9), torch.tensor([3])
    with pytest.raises(ValueError, match=r"\(batch, 13, 16\) from encode_tokens"):
        small_denoiser(text_dim=16, text_tokens=12)(noisy, steps, text=ENCODER.encode(TEXTS[:1]))
    pooled = small_denoiser(text_dim=16)
    with pytest.raises(ValueError, match="sentence embeddings"):
        pooled(noisy, steps, text=ENCODER.encode_tokens(TEXTS[:1], 12))
    with pytest.raises(ValueError, match="text_tokens"):
        DenoiserConfig(text_tokens=4)
    with pytest.raises(ValueError, match="text_layers"):
        DenoiserConfig(text_dim=16, text_layers=1)
    with pytest.raises(
        ValueError, match="hand_text_layers must be 0, or positive with hand_tokens"
    ):
        DenoiserConfig(text_dim=16, text_tokens=12, hand_text_layers=1)
    with pytest.raises(ValueError, match="hand_text_layers"):
        DenoiserConfig(hand_tokens=True, hand_text_layers=2)


@pytest.mark.parametrize("paths", WORD_PATHS)
def test_eval_decoder_path_equals_the_torch_decoder(paths, small_denoiser):
    # In eval mode the decoders run through scaled_dot_product_attention (decoder_inference);
    # they must give nn.TransformerDecoder's result (the training path, here with dropout off) on
    # every real frame, with padded frames and words and a dropped text in the batch.
    denoiser = small_denoiser(text_dim=16, text_tokens=12, **paths)
    text = denoiser.encode_text(ENCODER, TEXTS)
    noisy, steps = torch.randn(2, 20, 30, 9), torch.tensor([10, 600])
    padding = torch.zeros(2, 20, dtype=torch.bool)
    padding[1, 14:] = True
    drop = torch.tensor([False, True])
    kwargs = dict(text=text, padding_mask=padding, drop_text=drop)
    with torch.no_grad():
        fast = denoiser(noisy, steps, **kwargs)
        for module in denoiser.modules():
            if isinstance(module, torch.nn.Dropout):
                module.p = 0.0
            if isinstance(module, torch.nn.MultiheadAttention):
                module.dropout = 0.0
        reference = denoiser.train()(noisy, steps, **kwargs)
    real = ~padding
    assert (fast[0] - fast[1]).abs().max() > 1e-3
    torch.testing.assert_close(fast[real], reference[real], atol=1e-5, rtol=1e-5)
