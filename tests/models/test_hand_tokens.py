"""Denoisers with one token per hand and per patch of frames (``hand_tokens``, ``frames_per_token``)."""

import pytest
import torch

from both2hands.models import DenoiserConfig
from both2hands.text import TinyClipTextEncoder

ENCODER = TinyClipTextEncoder()
TEXTS = ["make a fist with the left hand", "wave with the right hand"]


def _config(hand_tokens=True, frames_per_token=2, body_joints=0) -> dict:
    text = {} if body_joints else {"text_dim": 16, "text_tokens": 12}
    return dict(
        body_joints=body_joints,
        hand_tokens=hand_tokens,
        frames_per_token=frames_per_token,
        dropout=0.0,
        **text,
    )


def _swap_hands(hands: torch.Tensor) -> torch.Tensor:
    return torch.cat((hands[:, :, 15:], hands[:, :, :15]), dim=2)


@pytest.mark.parametrize(
    ("hand_tokens", "frames_per_token"), [(True, 1), (True, 2), (False, 2), (True, 3)]
)
def test_any_length_is_cut_into_patches_and_padding_is_ignored(
    hand_tokens, frames_per_token, small_denoiser
):
    denoiser = small_denoiser(**_config(hand_tokens, frames_per_token))
    text = denoiser.encode_text(ENCODER, TEXTS)
    steps = torch.tensor([10, 600])
    noisy = torch.randn(2, 19, 30, 9)  # not a multiple of 2 or 3: the last patch is padded
    with torch.no_grad():
        output = denoiser(noisy, steps, text=text)
        assert output.shape == noisy.shape
        # Six more frames of padding, masked, leave the 19 real frames' prediction unchanged,
        # whatever the padding holds: a patch that mixes real and padded frames reads the
        # padded ones as zeros, as the patch padded inside the denoiser.
        padded = torch.cat((noisy, torch.randn(2, 6, 30, 9)), dim=1)
        mask = torch.zeros(2, 25, dtype=torch.bool)
        mask[:, 19:] = True
        longer = denoiser(padded, steps, text=text, padding_mask=mask)
    torch.testing.assert_close(longer[:, :19], output, atol=1e-5, rtol=1e-5)
    # The prediction does depend on the last real frame, which shares its patch with padding.
    with torch.no_grad():
        last = noisy.clone()
        last[:, 18] += 1.0
        assert (denoiser(last, steps, text=text) - output).abs().max() > 1e-4


@pytest.mark.parametrize("reader_layers", [0, 1])
def test_hand_identity_is_the_only_thing_that_tells_the_hands_apart(reader_layers, small_denoiser):
    # The left and right tokens of a patch share the patch's position, so with equal hand
    # embeddings the network is equivariant to swapping the hands; the learned identities break
    # it. They are also the per-hand reader's queries (hand_text_layers): equal ones read alike.
    denoiser = small_denoiser(**_config(), hand_text_layers=reader_layers)
    text = denoiser.encode_text(ENCODER, TEXTS)
    noisy, steps = torch.randn(2, 12, 30, 9), torch.tensor([10, 600])
    with torch.no_grad():
        swapped = _swap_hands(denoiser(_swap_hands(noisy), steps, text=text))
        assert (swapped - denoiser(noisy, steps, text=text)).abs().max() > 1e-3
        denoiser.hand_embedding[1] = denoiser.hand_embedding[0]
        torch.testing.assert_close(
            _swap_hands(denoiser(_swap_hands(noisy), steps, text=text)),
            denoiser(noisy, steps, text=text),
            atol=1e-5,
            rtol=1e-5,
        )


def test_one_token_per_frame_without_hand_tokens_is_the_paper_layout(small_denoiser):
    # frames_per_token=1 without hand tokens is the paper's denoiser: the parameters of the two
    # layouts load into each other, and the outputs agree.
    paper = small_denoiser(**_config(hand_tokens=False, frames_per_token=1))
    default = small_denoiser(text_dim=16, text_tokens=12)
    default.load_state_dict(paper.state_dict())
    text = paper.encode_text(ENCODER, TEXTS)
    noisy, steps = torch.randn(2, 9, 30, 9), torch.tensor([1, 999])
    with torch.no_grad():
        torch.testing.assert_close(
            paper(noisy, steps, text=text), default(noisy, steps, text=text), atol=0, rtol=0
        )


def test_body_condition_reaches_both_hands_tokens_and_training_mode_runs(small_denoiser):
    denoiser = small_denoiser(**_config(body_joints=22))
    noisy, body = torch.randn(2, 11, 30, 9), torch.randn(2, 11, 22, 9)
    steps = torch.tensor([10, 600])
    with torch.no_grad():
        output = denoiser(noisy, steps, body=body)
        moved = body.clone()
        moved[:, 4] += 1.0  # frame 4: patch 2 of each hand
        changed = denoiser(noisy, steps, body=moved) - output
    assert changed[:, :, :15].abs().max() > 1e-4 and changed[:, :, 15:].abs().max() > 1e-4
    denoiser.train()
    loss = (denoiser(noisy, steps, body=body) - noisy).pow(2).mean()
    loss.backward()
    assert denoiser.hand_embedding.grad.abs().sum() > 0


def test_bad_patch_settings_are_clear_errors(small_denoiser):
    with pytest.raises(ValueError, match="frames_per_token must be an integer from 1 to 64"):
        DenoiserConfig(frames_per_token=0)
    with pytest.raises(ValueError, match="hand_joints must be even"):
        DenoiserConfig(hand_joints=15, hand_tokens=True)
    denoiser = small_denoiser(**_config())
    text = denoiser.encode_text(ENCODER, TEXTS[:1])
    with pytest.raises(ValueError, match="exceeds the positional table"):
        denoiser(torch.randn(1, 2 * 1025, 30, 9), torch.tensor([3]), text=text)


def test_the_hand_reader_gives_each_hand_what_the_words_say_of_it(small_denoiser):
    # The reader's two codes (one per hand identity) are added to every token of their hand:
    # swapping the right hand's codes of two texts changes the right hand's prediction at every
    # frame (the left hand's too, through self-attention). Training mode (dropout 0) runs
    # torch's decoder, whose output a hook can replace; no text is dropped.
    denoiser = small_denoiser(**_config(), hand_text_layers=1).train()
    text = denoiser.encode_text(ENCODER, TEXTS)
    noisy, steps = torch.randn(2, 12, 30, 9), torch.tensor([10, 600])
    keep = torch.zeros(2, dtype=torch.bool)
    captured = []
    handle = denoiser.hand_reader.register_forward_hook(lambda m, i, out: captured.append(out))
    with torch.no_grad():
        output = denoiser(noisy, steps, text=text, drop_text=keep)
    handle.remove()
    (codes,) = captured
    assert codes.shape == (2, 2, 32)
    assert (codes[:, 0] - codes[:, 1]).abs().max() > 1e-3  # the two hands read differently

    def swap_right_codes(module, inputs, out):
        return torch.stack((out[:, 0], out.flip(0)[:, 1]), dim=1)

    handle = denoiser.hand_reader.register_forward_hook(swap_right_codes)
    with torch.no_grad():
        swapped = denoiser(noisy, steps, text=text, drop_text=keep)
    handle.remove()
    change = (swapped - output).abs().amax(dim=3)  # (batch, frames, joints)
    assert change[:, :, 15:].amax(dim=2).min() > 1e-4
